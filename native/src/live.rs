//! `--foxglove [ADDR]`: the log's channels served live over the Foxglove
//! WebSocket protocol by the Foxglove SDK's server (its own async runtime
//! and threads). The writer thread logs to it; the tick never does.

use std::sync::Arc;

use foxglove::websocket::Capability;
use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};

use crate::telemetry::{parse_live_addr, schema, Options, TOPICS};

/// How often (log time) the robot description is sent again, for viewers
/// that connect after the start.
const DESCRIBE_EVERY_NS: u64 = 1_000_000_000;

pub struct LiveOut {
    _context: Arc<Context>,
    channels: Vec<Option<Arc<RawChannel>>>,
    server: WebSocketServerHandle,
    described_at: Option<u64>,
    /// `ws://host:port` as bound (the port chosen when 0 was asked).
    pub addr: String,
}

impl LiveOut {
    pub fn start(addr: &str, o: &Options) -> Result<Self, String> {
        let (host, port) = parse_live_addr(addr)?;
        let context = Context::new();
        let mut channels = Vec::new();
        for (i, (topic, name, _)) in TOPICS.iter().enumerate() {
            if *topic == "/link" && !o.link {
                channels.push(None);
                continue;
            }
            let data = serde_json::to_vec(&schema(i)).map_err(|e| e.to_string())?;
            let channel = context
                .channel_builder(*topic)
                .message_encoding("json")
                .schema(Schema::new(*name, "jsonschema", data))
                .build_raw()
                .map_err(|e| format!("--foxglove: channel {topic}: {e}"))?;
            channels.push(Some(channel));
        }
        let server = WebSocketServer::new()
            .name("quadctl")
            .context(&context)
            .bind(host.clone(), port)
            .capabilities([Capability::Time])
            .start_blocking()
            .map_err(|e| format!("--foxglove: cannot listen on {host}:{port}: {e}"))?;
        let shown = if host.contains(':') {
            format!("[{host}]")
        } else {
            host
        };
        let addr = format!("ws://{shown}:{}", server.port());
        Ok(Self {
            _context: context,
            channels,
            server,
            described_at: None,
            addr,
        })
    }

    pub fn write(&mut self, topic: usize, log_ns: u64, data: &[u8]) {
        if let Some(Some(c)) = self.channels.get(topic) {
            c.log_with_meta(data, PartialMetadata::with_log_time(log_ns));
        }
        if topic == 0 {
            self.described_at = Some(log_ns);
        }
    }

    /// Sends the robot description again once a second of log time has
    /// passed, and the clock (the app's timeline follows the log's time).
    pub fn keep_described(&mut self, now_ns: u64, description: &[u8]) {
        self.server.broadcast_time(now_ns);
        if self
            .described_at
            .is_none_or(|t| now_ns.saturating_sub(t) >= DESCRIBE_EVERY_NS)
        {
            self.write(0, now_ns, description);
        }
    }

    pub fn stop(self) {
        self.server.stop().wait_blocking();
    }
}
