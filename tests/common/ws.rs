//! A websocket client of the daemon's control protocol (docs/protocol.md): connect and read the
//! `hello`, send a command with an id and wait for its reply or error (state messages skipped).

use std::net::TcpStream;

use serde_json::{Value, json};
use tungstenite::{Message, WebSocket, stream::MaybeTlsStream};

use super::Daemon;

/// A websocket session with the daemon.
pub type Ws = WebSocket<MaybeTlsStream<TcpStream>>;

/// Connects with the token and checks the greeting (`hello`, protocol version 1).
pub fn connect(d: &Daemon) -> Ws {
    let (mut ws, _) = tungstenite::connect(d.ws_url()).expect("websocket connects");
    let hello: Value = serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
    assert_eq!(hello["type"], "hello", "{hello}");
    assert_eq!(hello["v"], 1, "{hello}");
    ws
}

/// Sends `cmd` with `id` and returns the reply or error carrying that id.
pub fn cmd(ws: &mut Ws, id: u64, cmd: Value) -> Value {
    let mut msg = cmd;
    msg["id"] = json!(id);
    ws.send(Message::text(msg.to_string())).unwrap();
    loop {
        let m: Value = serde_json::from_str(ws.read().unwrap().to_text().unwrap()).unwrap();
        if (m["type"] == "reply" || m["type"] == "error") && m["id"] == json!(id) {
            return m;
        }
    }
}
