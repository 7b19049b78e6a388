//! Studies run end to end: the corrective-demonstrations paper's Table I policies and its
//! clean-versus-LeapMotion comparison, from simulated demonstrators to tables and plots.
