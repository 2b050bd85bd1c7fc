//! The MCAP file the recorder writes.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;

use super::{schema, Options, LINK, TOPICS};

/// The MCAP file: one schema and one channel per topic, the URDF attached,
/// the command line as metadata.
pub struct McapOut {
    w: mcap::Writer<BufWriter<File>>,
    channels: Vec<Option<u16>>,
    sequence: u32,
}

impl McapOut {
    pub fn create(path: &str, o: &Options) -> Result<Self, String> {
        let file = File::create(path).map_err(|e| format!("cannot create log '{path}': {e}"))?;
        let err = |e: mcap::McapError| format!("cannot write log '{path}': {e}");
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Lz4))
            .profile("")
            .library(format!("quadctl {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(err)?;
        let mut channels = Vec::new();
        for (i, (topic, name, _)) in TOPICS.iter().enumerate() {
            if i == LINK && !o.link {
                channels.push(None);
                continue;
            }
            let schema = serde_json::to_vec(&schema(i)).map_err(|e| e.to_string())?;
            let sid = w.add_schema(name, "jsonschema", &schema).map_err(err)?;
            let cid = w
                .add_channel(sid, topic, "json", &BTreeMap::new())
                .map_err(err)?;
            channels.push(Some(cid));
        }
        w.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: "robot.urdf".into(),
            media_type: "application/xml".into(),
            data: std::borrow::Cow::Borrowed(o.urdf.as_bytes()),
        })
        .map_err(err)?;
        w.write_metadata(&mcap::records::Metadata {
            name: "quadctl".into(),
            metadata: o.metadata.clone(),
        })
        .map_err(err)?;
        Ok(Self {
            w,
            channels,
            sequence: 0,
        })
    }

    pub fn write(
        &mut self,
        topic: usize,
        log_ns: u64,
        publish_ns: u64,
        data: &[u8],
    ) -> Result<(), String> {
        let Some(channel_id) = self.channels[topic] else {
            return Ok(());
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.w
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time: log_ns,
                    publish_time: publish_ns,
                },
                data,
            )
            .map_err(|e| e.to_string())
    }

    pub fn finish(mut self) -> Result<(), String> {
        self.w.finish().map_err(|e| e.to_string())?;
        Ok(())
    }
}
