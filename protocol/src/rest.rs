//! The small bodies of the REST API that are not another module's: [`Health`]
//! (`GET /api/health`), [`ErrorBody`] (every refusal), [`Uploaded`] (`POST /api/demos`) and
//! [`QueuePolicyInfo`] (`GET /api/queue/policy`) and [`TagsPatch`] (`PATCH /api/demos/{id}`).

use serde::{Deserialize, Serialize};

use crate::demo::DemoRecord;
use crate::tags::Tags;

/// `GET /api/health`: the daemon is up.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Health {
    /// Always true.
    pub ok: bool,
    /// The daemon's version.
    pub version: String,
}

/// Every refusal of the API: what was wrong and, where there is one, the fix.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorBody {
    /// The message.
    pub error: String,
}

/// `POST /api/demos`' answer: the demos stored (a pickle may hold several).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Uploaded {
    /// Their records, in the upload's order.
    pub demos: Vec<DemoRecord>,
}

/// `GET /api/queue/policy`: whether π0 (the policy whose failures the queue holds) is known.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct QueuePolicyInfo {
    /// A policy is known.
    pub loaded: bool,
    /// Where it came from (its file), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// `PATCH /api/demos/{id}`: the demo's tags from now on (checked: [`crate::check_tags`];
/// `excluded` keeps it out of training).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TagsPatch {
    /// The tags.
    pub tags: Tags,
}
