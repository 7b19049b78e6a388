//! [`Client`]: the one typed client of a daemon's HTTP API for jobs and demos — used by the
//! worker ([`crate::worker`]), the study's pool executor and the end-to-end tests. Blocking
//! (`ureq`); a 409 on a job route becomes [`ClientError::LeaseLost`], a 401 says where the token
//! comes from.

use std::io::Read;
use std::time::Duration;

use protocol::DemoRecord;
use protocol::rest::Uploaded;
use serde::Serialize;

use crate::model::{
    Claim, ClaimRequest, FailRequest, Job, JobRequest, LeaseReply, LeaseRequest, ProgressReport, RANKING_FILE,
    RankConfig, Ranking,
};

/// What a call to the daemon can end in, besides its answer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ClientError {
    /// The daemon could not be reached (worth retrying).
    #[error("{url}: {message}")]
    Transport {
        /// The request.
        url: String,
        /// What failed.
        message: String,
    },
    /// The daemon answered with an error status.
    #[error("{url}: HTTP {status}: {message}")]
    Http {
        /// The request.
        url: String,
        /// The status.
        status: u16,
        /// The daemon's `error` text.
        message: String,
    },
    /// The lease is stale (409): someone else owns the job now, or it was cancelled.
    #[error("job {job}: {message}")]
    LeaseLost {
        /// The job.
        job: i64,
        /// The daemon's explanation.
        message: String,
    },
    /// The daemon sent something this client does not understand.
    #[error("{url}: unexpected answer: {message}")]
    Protocol {
        /// The request.
        url: String,
        /// What was wrong.
        message: String,
    },
}

impl ClientError {
    /// Worth retrying: the network, or the daemon's 5xx.
    pub fn is_transient(&self) -> bool {
        match self {
            ClientError::Transport { .. } => true,
            ClientError::Http { status, .. } => *status >= 500,
            _ => false,
        }
    }
}

/// A blocking client of a daemon's jobs API.
#[derive(Clone)]
pub struct Client {
    agent: ureq::Agent,
    base: String,
    auth: String,
}

impl Client {
    /// A client of the daemon at `base` (e.g. `http://127.0.0.1:8080`) with its access token.
    pub fn new(base: &str, token: &str) -> Client {
        let agent =
            ureq::AgentBuilder::new().timeout_connect(Duration::from_secs(5)).timeout(Duration::from_secs(300)).build();
        Client { agent, base: base.trim_end_matches('/').to_string(), auth: format!("Bearer {token}") }
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// Sends a request; a 409 on a job route becomes [`ClientError::LeaseLost`].
    fn call(&self, method: &str, path: &str, job: Option<i64>, body: Body<'_>) -> Result<ureq::Response, ClientError> {
        let url = self.url(path);
        let req = self.agent.request(method, &url).set("Authorization", &self.auth);
        let sent = match body {
            Body::Empty => req.call(),
            Body::Json(text) => req.set("Content-Type", "application/json").send_string(text),
            Body::Bytes(bytes, mime) => req.set("Content-Type", mime).send_bytes(bytes),
        };
        match sent {
            Ok(resp) => Ok(resp),
            Err(ureq::Error::Status(status, resp)) => {
                let body = resp.into_string().unwrap_or_default();
                let message = serde_json::from_str::<serde_json::Value>(&body)
                    .ok()
                    .and_then(|v| v["error"].as_str().map(str::to_string))
                    .unwrap_or(body);
                match (status, job) {
                    (409, Some(job)) => Err(ClientError::LeaseLost { job, message }),
                    (401, _) => Err(ClientError::Http {
                        url,
                        status,
                        message: format!("{message} (give the token `dexrec serve` printed with --token)"),
                    }),
                    _ => Err(ClientError::Http { url, status, message }),
                }
            }
            Err(e) => Err(ClientError::Transport { url, message: e.to_string() }),
        }
    }

    fn json<T: serde::de::DeserializeOwned>(&self, path: &str, resp: ureq::Response) -> Result<T, ClientError> {
        let bytes = read_all(&self.url(path), resp)?;
        serde_json::from_slice(&bytes)
            .map_err(|e| ClientError::Protocol { url: self.url(path), message: format!("{e}") })
    }

    fn post_json<B: Serialize, T: serde::de::DeserializeOwned>(
        &self,
        path: &str,
        job: Option<i64>,
        body: &B,
    ) -> Result<T, ClientError> {
        let text = serde_json::to_string(body)
            .map_err(|e| ClientError::Protocol { url: self.url(path), message: e.to_string() })?;
        let resp = self.call("POST", path, job, Body::Json(&text))?;
        self.json(path, resp)
    }

    /// `POST /api/jobs/claim`: the oldest claimable job, or `None`.
    pub fn claim(&self, worker: &str, lease_s: f64) -> Result<Option<Claim>, ClientError> {
        let path = "/api/jobs/claim";
        let body = serde_json::to_string(&ClaimRequest { worker: worker.into(), lease_s }).unwrap_or_default();
        let resp = self.call("POST", path, None, Body::Json(&body))?;
        if resp.status() == 204 {
            return Ok(None);
        }
        self.json(path, resp).map(Some)
    }

    /// `POST /api/jobs/{id}/progress`: heartbeat + progress.
    pub fn progress(&self, id: i64, report: &ProgressReport) -> Result<LeaseReply, ClientError> {
        self.post_json(&format!("/api/jobs/{id}/progress"), Some(id), report)
    }

    /// `PUT /api/jobs/{id}/checkpoint?lease=`.
    pub fn put_checkpoint(&self, id: i64, lease: &str, bytes: &[u8]) -> Result<(), ClientError> {
        let path = format!("/api/jobs/{id}/checkpoint?lease={lease}");
        self.call("PUT", &path, Some(id), Body::Bytes(bytes, "application/json"))?;
        Ok(())
    }

    /// `GET /api/jobs/{id}/checkpoint`.
    pub fn checkpoint(&self, id: i64) -> Result<Vec<u8>, ClientError> {
        let path = format!("/api/jobs/{id}/checkpoint");
        let resp = self.call("GET", &path, Some(id), Body::Empty)?;
        read_all(&self.url(&path), resp)
    }

    /// `PUT /api/jobs/{id}/files/{name}?lease=`.
    pub fn put_file(&self, id: i64, lease: &str, name: &str, bytes: &[u8]) -> Result<(), ClientError> {
        let path = format!("/api/jobs/{id}/files/{name}?lease={lease}");
        self.call("PUT", &path, Some(id), Body::Bytes(bytes, "application/octet-stream"))?;
        Ok(())
    }

    /// `POST /api/jobs/{id}/complete`.
    pub fn complete(&self, id: i64, lease: &str) -> Result<Job, ClientError> {
        self.post_json(&format!("/api/jobs/{id}/complete"), Some(id), &LeaseRequest { lease: lease.into() })
    }

    /// `POST /api/jobs/{id}/fail`.
    pub fn fail(&self, id: i64, lease: &str, error: &str) -> Result<Job, ClientError> {
        let body = FailRequest { lease: lease.into(), error: error.into() };
        self.post_json(&format!("/api/jobs/{id}/fail"), Some(id), &body)
    }

    /// `POST /api/jobs/{id}/release`.
    pub fn release(&self, id: i64, lease: &str) -> Result<Job, ClientError> {
        self.post_json(&format!("/api/jobs/{id}/release"), Some(id), &LeaseRequest { lease: lease.into() })
    }

    /// `GET /api/demos/{id}/file`: a stored demo's episode MCAP (checksum verified by the
    /// daemon).
    pub fn demo_file(&self, id: i64) -> Result<Vec<u8>, ClientError> {
        let path = format!("/api/demos/{id}/file");
        let resp = self.call("GET", &path, None, Body::Empty)?;
        read_all(&self.url(&path), resp)
    }

    /// `POST /api/demos`: stores an episode MCAP or a DAPG pickle (each of its demos); returns
    /// the stored records in order.
    pub fn upload_demos(&self, bytes: &[u8]) -> Result<Vec<DemoRecord>, ClientError> {
        let path = "/api/demos";
        let resp = self.call("POST", path, None, Body::Bytes(bytes, "application/octet-stream"))?;
        self.json::<Uploaded>(path, resp).map(|u| u.demos)
    }

    /// `POST /api/jobs`: queues a job.
    pub fn create_job(&self, req: &JobRequest) -> Result<Job, ClientError> {
        self.post_json("/api/jobs", None, req)
    }

    /// `POST /api/jobs` `{"kind": "rank", "rank": ...}`: queues a ranking job.
    pub fn submit_rank(&self, rank: &RankConfig) -> Result<Job, ClientError> {
        self.create_job(&JobRequest::rank(*rank))
    }

    /// `GET /api/jobs/{id}/files/ranking.json` of a done ranking job, parsed.
    pub fn ranking(&self, id: i64) -> Result<Ranking, ClientError> {
        let bytes = self.result_file(id, RANKING_FILE)?;
        serde_json::from_slice(&bytes).map_err(|e| ClientError::Protocol {
            url: self.url(&format!("/api/jobs/{id}/files/{RANKING_FILE}")),
            message: e.to_string(),
        })
    }

    /// `GET /api/jobs/{id}`.
    pub fn job(&self, id: i64) -> Result<Job, ClientError> {
        let path = format!("/api/jobs/{id}");
        let resp = self.call("GET", &path, None, Body::Empty)?;
        self.json(&path, resp)
    }

    /// `GET /api/jobs/{id}/files/{name}`: a result of a done job.
    pub fn result_file(&self, id: i64, name: &str) -> Result<Vec<u8>, ClientError> {
        let path = format!("/api/jobs/{id}/files/{name}");
        let resp = self.call("GET", &path, None, Body::Empty)?;
        read_all(&self.url(&path), resp)
    }

    /// The daemon's base URL.
    pub fn base(&self) -> &str {
        &self.base
    }
}

/// A request body.
enum Body<'a> {
    Empty,
    Json(&'a str),
    Bytes(&'a [u8], &'a str),
}

fn read_all(url: &str, resp: ureq::Response) -> Result<Vec<u8>, ClientError> {
    let mut bytes = Vec::new();
    resp.into_reader()
        .read_to_end(&mut bytes)
        .map_err(|e| ClientError::Transport { url: url.to_string(), message: format!("reading the answer: {e}") })?;
    Ok(bytes)
}
