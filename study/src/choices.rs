//! How the study fills the paper's gaps (which space RL runs in, how π0 is trained, which demos
//! the nested sets share, where the corrective states come from, how success is measured):
//! [`CHOICES`], recorded in `manifest.json` and described in the README.

/// The paper's gaps and how this study fills them (also in the README).
pub const CHOICES: [&str; 8] = [
    "RL runs in the full space for every policy and for π0 (the paper trains π0 and the final policies \
     'in the full operating space').",
    "π0 is trained like the final policies (same iterations unless --pi0-iterations), with the first training \
     seed; its final policy is ranked.",
    "10-O and 20-O are the first 10 and 20 of the 30 originals; 10-R is the first 10 of the 20 random extras.",
    "Random extras are drawn from the full space with seed demo_seed + 1 (not from the evaluation set).",
    "Corrective states are π0's K worst failures (lowest return) on the same evaluation states the table uses; \
     if π0 fails on fewer than K, the lowest-return successes fill up (counted in topped_up).",
    "Demonstrations are recorded once and shared by every training seed; only the RL seed varies (mean ± sample \
     std over seeds).",
    "H1 compares 30-O from joint-level demos (glove-like) with 30-O from the same demonstrator at the same \
     states seen through synthesized Leap frames, a LeapMotion-like sensor model and the real retargeting.",
    "Success is measured with the mean action after BC (iteration 0) and every eval_every iterations, on a \
     prefix of the fixed 1000-state full-space set (seed 0).",
];
