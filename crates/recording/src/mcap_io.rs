//! Thin helpers over the `mcap` crate: a writer with one JSON channel per topic (zstd chunks,
//! chunk CRCs), and a checked reader that reports how much of a damaged file is readable.

use std::collections::{BTreeMap, HashMap};
use std::io::{Seek, Write};
use std::path::Path;

use anyhow::{anyhow, Context};
use serde::Serialize;

/// MCAP writer with named JSON topics.
pub struct McapOut<W: Write + Seek> {
    w: mcap::Writer<W>,
    channels: HashMap<String, u16>,
    sequence: u32,
}

impl<W: Write + Seek> McapOut<W> {
    pub fn new(w: W) -> anyhow::Result<Self> {
        let opts = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .calculate_chunk_crcs(true)
            .profile("")
            .library(format!("hevmpc {}", env!("CARGO_PKG_VERSION")));
        Ok(McapOut {
            w: opts.create(w)?,
            channels: HashMap::new(),
            sequence: 0,
        })
    }

    /// Declares a topic with its JSON Schema.
    pub fn topic(&mut self, topic: &str, schema_name: &str, schema: &str) -> anyhow::Result<()> {
        let sid = self
            .w
            .add_schema(schema_name, "jsonschema", schema.as_bytes())?;
        let cid = self.w.add_channel(sid, topic, "json", &BTreeMap::new())?;
        self.channels.insert(topic.to_string(), cid);
        Ok(())
    }

    /// Writes one message; `time_ns` is the simulated time.
    pub fn write<T: Serialize>(
        &mut self,
        topic: &str,
        time_ns: u64,
        msg: &T,
    ) -> anyhow::Result<()> {
        let cid = *self
            .channels
            .get(topic)
            .ok_or_else(|| anyhow!("internal: topic {topic} not declared"))?;
        let data = serde_json::to_vec(msg)?;
        self.sequence += 1;
        self.w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: cid,
                sequence: self.sequence,
                log_time: time_ns,
                publish_time: time_ns,
            },
            &data,
        )?;
        Ok(())
    }

    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> anyhow::Result<()> {
        self.w.write_metadata(&mcap::records::Metadata {
            name: name.to_string(),
            metadata: entries,
        })?;
        Ok(())
    }

    /// Closes the current chunk and flushes it to the file (what a crash can no longer lose).
    pub fn flush(&mut self) -> anyhow::Result<()> {
        self.w.flush()?;
        Ok(())
    }

    pub fn finish(mut self) -> anyhow::Result<()> {
        self.w.finish()?;
        Ok(())
    }

    /// Finishes the file and hands back the underlying writer.
    pub fn into_inner(mut self) -> anyhow::Result<W> {
        self.w.finish()?;
        Ok(self.w.into_inner())
    }
}

/// One message read back: topic, schema encoding and JSON body.
pub struct ReadMessage {
    pub topic: String,
    pub schema_encoding: String,
    pub data: Vec<u8>,
}

/// What was readable from a file.
pub struct ReadResult {
    pub messages: Vec<ReadMessage>,
    /// Set when the file is damaged: the reason, after `messages.len()` good messages.
    pub damage: Option<String>,
}

/// Largest record (and decompressed chunk) the reader accepts, bytes. hevmpc writes chunks of
/// a few hundred KiB; anything larger is damage, refused before it is allocated.
pub const MAX_RECORD_BYTES: usize = 64 << 20;
/// Largest recording the readers open, bytes (a 5 000 km route is about 300 MB).
pub const MAX_FILE_BYTES: u64 = 2 << 30;

/// Reads all messages of a regular file into memory ([`for_each_message`], collected).
pub fn read_all(path: &Path) -> anyhow::Result<ReadResult> {
    let mut messages = Vec::new();
    let damage = for_each_message(path, |topic, schema_encoding, data| {
        messages.push(ReadMessage {
            topic: topic.to_string(),
            schema_encoding: schema_encoding.to_string(),
            data: data.to_vec(),
        })
    })?;
    Ok(ReadResult { messages, damage })
}

/// Hands every message of a regular file to `visit` (topic, schema encoding, body) as it is
/// read, so that memory does not grow with the file: chunk CRCs are checked before any message
/// of the chunk is used, records and chunks larger than [`MAX_RECORD_BYTES`] are refused before
/// they are allocated. A file that is not MCAP is an error; a damaged one has had the messages
/// of the chunks before the damage visited, and the damage is returned.
pub fn for_each_message(
    path: &Path,
    mut visit: impl FnMut(&str, &str, &[u8]),
) -> anyhow::Result<Option<String>> {
    let file =
        std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
    let meta = file
        .metadata()
        .with_context(|| format!("{}: cannot read", path.display()))?;
    if !meta.is_file() {
        return Err(anyhow!("{}: not a regular file", path.display()));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(anyhow!(
            "{}: {} bytes, more than the {} bytes a recording may have",
            path.display(),
            meta.len(),
            MAX_FILE_BYTES
        ));
    }
    let mut source = std::io::BufReader::new(file.take(MAX_FILE_BYTES));
    let mut magic = [0u8; 8];
    use std::io::Read;
    if source.read_exact(&mut magic).is_err() || magic != *mcap::MAGIC {
        return Err(anyhow!("{}: not an MCAP file (bad magic)", path.display()));
    }
    let opts = mcap::sans_io::LinearReaderOptions::default()
        .with_skip_start_magic(true)
        .with_prevalidate_chunk_crcs(true)
        .with_record_length_limit(MAX_RECORD_BYTES);
    let reader = mcap::io::MessageReader::new_with_options(source, opts);
    let mut damage = None;
    // The parser is third-party code reading hostile bytes: a panic in it is damage, not a crash.
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        for m in reader {
            match m {
                Ok(m) => visit(
                    &m.channel.topic,
                    m.channel
                        .schema
                        .as_ref()
                        .map_or("", |s| s.encoding.as_str()),
                    &m.data,
                ),
                Err(e) => {
                    damage = Some(e.to_string());
                    break;
                }
            }
        }
    }));
    if outcome.is_err() {
        damage = Some("the MCAP parser failed on malformed data".to_string());
    }
    Ok(damage)
}
