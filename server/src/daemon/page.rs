//! The control page's files: the copy embedded in the binary (the page, and the three.js files
//! it imports; see `server/build.rs`), or a working copy on disk (`dexrec serve --web DIR`, for
//! developing the page without rebuilding). Either way the page is at `/` and three.js under
//! `/vendor/three/`.

use std::path::PathBuf;

use axum::Router;
use axum::http::{StatusCode, Uri, header};
use axum::response::{IntoResponse, Response};

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/web_files.rs"));
}

/// Where the page comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PageSource {
    /// The files built into the binary.
    Embedded,
    /// A directory laid out as `web/` is (its `node_modules/three` serves `/vendor/three`).
    Dir(PathBuf),
}

impl PageSource {
    /// Says where the page comes from, for the log.
    pub fn describe(&self) -> String {
        match self {
            PageSource::Embedded => format!("the page built into this binary ({} files)", embedded::WEB_FILES.len()),
            PageSource::Dir(d) => format!("the page in {}", d.display()),
        }
    }

    /// Adds the page's routes (the fallback and `/vendor/three`) to `router`.
    pub fn serve<S: Clone + Send + Sync + 'static>(&self, router: Router<S>) -> Router<S> {
        match self {
            PageSource::Embedded => router.fallback(embedded_file),
            PageSource::Dir(dir) => router
                .nest_service("/vendor/three", tower_http::services::ServeDir::new(dir.join("node_modules/three")))
                .fallback_service(tower_http::services::ServeDir::new(dir)),
        }
    }
}

/// The embedded file at `path` (no leading `/`; empty or a directory: its `index.html`).
pub fn embedded(path: &str) -> Option<&'static [u8]> {
    let path = if path.is_empty() || path.ends_with('/') { format!("{path}index.html") } else { path.to_string() };
    embedded::WEB_FILES.iter().find(|(p, _)| *p == path).map(|(_, bytes)| *bytes)
}

/// The Content-Type of a file, by its extension.
pub fn content_type(path: &str) -> &'static str {
    match path.rsplit('.').next().unwrap_or_default() {
        "html" => "text/html; charset=utf-8",
        "js" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "ico" => "image/x-icon",
        "json" | "webmanifest" => "application/json",
        _ => "application/octet-stream",
    }
}

async fn embedded_file(uri: Uri) -> Response {
    let path = uri.path().trim_start_matches('/');
    let file = if path.is_empty() || path.ends_with('/') { format!("{path}index.html") } else { path.to_string() };
    match embedded(&file) {
        Some(bytes) => ([(header::CONTENT_TYPE, content_type(&file))], bytes).into_response(),
        None => (StatusCode::NOT_FOUND, "not found").into_response(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_binary_carries_the_page_and_the_three_js_it_imports() {
        let index = std::str::from_utf8(embedded("").expect("index.html")).unwrap();
        assert!(index.contains("/app.js"), "the page's entry module is referenced");
        assert!(embedded("app.js").is_some() && embedded("style.css").is_some());
        assert_eq!(embedded("index.html"), embedded(""));
        assert!(embedded("package.json").is_none() && embedded("package-lock.json").is_none());
        // three.js: the module the import map names, what it re-exports, and the addon the 3D
        // view imports — but not the whole package.
        assert!(
            embedded("vendor/three/build/three.module.js").is_some(),
            "three.js was not embedded: run `make web` before building"
        );
        assert!(embedded("vendor/three/build/three.core.js").is_some());
        assert!(embedded("vendor/three/examples/jsm/controls/OrbitControls.js").is_some());
        assert!(embedded("vendor/three/build/three.cjs").is_none());
        let total: usize = embedded::WEB_FILES.iter().map(|(_, b)| b.len()).sum();
        assert!(total < 4 << 20, "the embedded page is {total} bytes");
        assert_eq!(content_type("a/b.js"), "text/javascript; charset=utf-8");
    }
}
