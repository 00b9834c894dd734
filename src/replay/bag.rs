//! Reading a ROS 2 bag: a rosbag2 directory (its `metadata.yaml` names the storage and the
//! files) or one `.mcap` / `.db3` file, recognised by its first bytes. Only the wanted topic's
//! messages are kept, in bag order (file order: log order in MCAP, insertion order in sqlite3),
//! each with its receive time (the bag's timestamp) and its CDR bytes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::cdr::WRENCH_STAMPED;

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";
const SQLITE_MAGIC: &[u8] = b"SQLite format 3\0";
const ROS1_MAGIC: &[u8] = b"#ROSBAG V";

/// One message of the wanted topic.
#[derive(Clone, Debug, PartialEq)]
pub struct Raw {
    /// The bag's timestamp (receive time), ns since the epoch.
    pub receive_ns: u64,
    pub data: Vec<u8>,
}

/// The wanted topic's messages of one bag.
#[derive(Clone, Debug, Default)]
pub struct BagMessages {
    /// `mcap` or `sqlite3`.
    pub storage: &'static str,
    /// The topic as found in the bag (with its leading `/`).
    pub topic: String,
    pub messages: Vec<Raw>,
    /// Where and why reading stopped early (a truncated or damaged file), if it did.
    pub truncated: Option<String>,
}

/// What one storage file holds: the wanted topic's messages and every topic's type and count.
#[derive(Default)]
struct FileRead {
    messages: Vec<Raw>,
    topics: BTreeMap<String, (String, u64)>,
    truncated: Option<String>,
}

/// `/wrench` for `wrench` or `/wrench`.
pub fn absolute_topic(topic: &str) -> String {
    if topic.starts_with('/') {
        topic.to_string()
    } else {
        format!("/{topic}")
    }
}

/// Reads `topic` (type `WrenchStamped`) from the bag at `path`. The error is the user-facing
/// message (exit 2); a truncated file is not an error but [`BagMessages::truncated`].
pub fn read(path: &Path, topic: &str) -> Result<BagMessages, String> {
    read_typed(path, topic, WRENCH_STAMPED, "--topic")
        .and_then(|found| found.ok_or_else(|| unreachable_topic(path, topic)))
}

/// The message that `read_typed` cannot give `None` for a wanted `--topic`.
fn unreachable_topic(path: &Path, topic: &str) -> String {
    format!("{}: --topic: no topic {topic} in the bag", path.display())
}

/// The messages of `topic` (of type `ty`) in the bag, or `None` when it has no such topic and
/// `flag` is not `--topic` (an optional topic). A topic of another type is an error naming
/// `flag`.
pub fn read_typed(
    path: &Path,
    topic: &str,
    ty: &str,
    flag: &str,
) -> Result<Option<BagMessages>, String> {
    let optional = flag != "--topic";
    let topic = absolute_topic(topic);
    let shown = path.display();
    let (storage, files) = if path.is_dir() {
        let meta = path.join("metadata.yaml");
        if !meta.is_file() {
            return Err(format!(
                "{shown}: not a bag: a directory without metadata.yaml (give a rosbag2 directory, or one .mcap or .db3 file)"
            ));
        }
        from_metadata(path, &meta)?
    } else if path.is_file() {
        (storage_of_file(path)?, vec![path.to_path_buf()])
    } else {
        return Err(format!("{shown}: no such file or directory"));
    };
    let mut all = FileRead::default();
    for file in &files {
        let one = match storage {
            "mcap" => read_mcap(file, &topic, ty)?,
            _ => read_sqlite(file, &topic, ty)?,
        };
        all.messages.extend(one.messages);
        for (name, (ty, n)) in one.topics {
            all.topics.entry(name).or_insert((ty, 0)).1 += n;
        }
        if let Some(why) = one.truncated {
            all.truncated = Some(format!("{}: {why}", file.display()));
            break;
        }
    }
    match all.topics.get(&topic) {
        None if optional => Ok(None),
        None => {
            let listed: Vec<String> = all
                .topics
                .iter()
                .map(|(name, (ty, n))| format!("{name} ({ty}, {n} messages)"))
                .collect();
            let listed = if listed.is_empty() {
                "none".to_string()
            } else {
                listed.join(", ")
            };
            let cut = all
                .truncated
                .as_ref()
                .map_or(String::new(), |t| format!(" (the bag is truncated: {t})"));
            Err(format!(
                "{shown}: --topic: no topic {topic} in the bag{cut}; its topics: {listed}"
            ))
        }
        Some((found, _)) if found != ty => Err(format!(
            "{shown}: {flag}: {topic} has type {found}, not {ty}"
        )),
        Some(_) => Ok(Some(BagMessages {
            storage,
            topic,
            messages: all.messages,
            truncated: all.truncated,
        })),
    }
}

/// The storage of one file, from its first bytes.
fn storage_of_file(path: &Path) -> Result<&'static str, String> {
    let shown = path.display();
    let mut head = [0u8; 16];
    let n = {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(|e| format!("{shown}: {e}"))?;
        let mut n = 0;
        while n < head.len() {
            match f.read(&mut head[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) => return Err(format!("{shown}: {e}")),
            }
        }
        n
    };
    let head = &head[..n];
    if head.starts_with(MCAP_MAGIC) {
        Ok("mcap")
    } else if head.starts_with(SQLITE_MAGIC) {
        Ok("sqlite3")
    } else if head.starts_with(ROS1_MAGIC) {
        Err(format!(
            "{shown}: a ROS 1 bag, a storage format replay does not read (it reads ROS 2 bags: mcap and sqlite3; convert with `rosbags-convert`)"
        ))
    } else {
        Err(format!(
            "{shown}: not a bag: neither MCAP nor sqlite3 (give a rosbag2 directory, or one .mcap or .db3 file)"
        ))
    }
}

/// The storage and the files of a rosbag2 directory, from its `metadata.yaml`.
fn from_metadata(dir: &Path, meta: &Path) -> Result<(&'static str, Vec<PathBuf>), String> {
    let shown = meta.display();
    let text = std::fs::read_to_string(meta).map_err(|e| format!("{shown}: {e}"))?;
    let yaml: serde_yaml::Value = serde_yaml::from_str(&text)
        .map_err(|e| format!("{shown}: not a bag: metadata.yaml is not YAML ({e})"))?;
    let info = yaml.get("rosbag2_bagfile_information").ok_or_else(|| {
        format!("{shown}: not a bag: no rosbag2_bagfile_information in metadata.yaml")
    })?;
    let text_of = |key: &str| info.get(key).and_then(|v| v.as_str()).unwrap_or("");
    let storage = match text_of("storage_identifier") {
        "mcap" => "mcap",
        "sqlite3" => "sqlite3",
        "" => return Err(format!("{shown}: not a bag: no storage_identifier")),
        other => {
            return Err(format!(
                "{shown}: storage_identifier {other} is a storage format replay does not read (it reads mcap and sqlite3)"
            ))
        }
    };
    let compression = text_of("compression_format");
    if !compression.is_empty() {
        return Err(format!(
            "{shown}: a bag compressed with {compression} (compression_mode {}), which replay does not read; decompress it first (`ros2 bag convert`)",
            text_of("compression_mode")
        ));
    }
    let files: Vec<PathBuf> = info
        .get("relative_file_paths")
        .and_then(|v| v.as_sequence())
        .map(|s| {
            s.iter()
                .filter_map(|p| p.as_str())
                .map(|p| dir.join(p))
                .collect()
        })
        .unwrap_or_default();
    if files.is_empty() {
        return Err(format!("{shown}: not a bag: no relative_file_paths"));
    }
    if let Some(missing) = files.iter().find(|f| !f.is_file()) {
        return Err(format!(
            "{shown}: lists {}, which does not exist",
            missing.display()
        ));
    }
    Ok((storage, files))
}

fn read_mcap(path: &Path, topic: &str, wanted_ty: &str) -> Result<FileRead, String> {
    let shown = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("{shown}: {e}"))?;
    if !bytes.starts_with(MCAP_MAGIC) {
        return Err(format!("{shown}: not an MCAP file"));
    }
    let mut out = FileRead::default();
    let stream = mcap::MessageStream::new(&bytes).map_err(|e| format!("{shown}: {e}"))?;
    let mut last_time = None;
    for (seen, m) in stream.enumerate() {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                let at = match last_time {
                    Some(t) => format!("after message {seen} (log time {t} ns)"),
                    None => "before the first message".to_string(),
                };
                out.truncated = Some(format!("reading stopped {at}: {e}"));
                break;
            }
        };
        last_time = Some(m.log_time);
        let ty = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
        let ty = if m.channel.message_encoding == "cdr" {
            ty.to_string()
        } else {
            format!("{ty} in {}", m.channel.message_encoding)
        };
        let entry = out.topics.entry(m.channel.topic.clone()).or_insert((ty, 0));
        entry.1 += 1;
        if m.channel.topic == topic && entry.0 == wanted_ty {
            out.messages.push(Raw {
                receive_ns: m.log_time,
                data: m.data.into_owned(),
            });
        }
    }
    Ok(out)
}

/// A `.db3` shorter than its header says (a recording cut off): sqlite refuses to read any of
/// it, so the rows are read from a copy whose header counts the whole pages present, up to
/// the first missing page. Returns that copy and what is missing, or `None` for a whole file.
fn short_sqlite(path: &Path) -> Result<Option<(TempFile, String)>, String> {
    let shown = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("{shown}: {e}"))?;
    let (Some(size), Some(pages)) = (bytes.get(16..18), bytes.get(28..32)) else {
        return Ok(None);
    };
    let page = match u16::from_be_bytes([size[0], size[1]]) {
        1 => 65536,
        p => usize::from(p),
    };
    let pages = u32::from_be_bytes([pages[0], pages[1], pages[2], pages[3]]) as usize;
    if page < 512 || bytes.len() >= pages * page {
        return Ok(None);
    }
    let whole = bytes.len() / page;
    let why = format!(
        "the file is {} bytes, its header says {pages} pages of {page} bytes",
        bytes.len()
    );
    let mut copy = bytes[..whole * page].to_vec();
    copy[28..32].copy_from_slice(&(whole as u32).to_be_bytes());
    let tmp = TempFile::new("db3")?;
    std::fs::write(&tmp.0, copy).map_err(|e| format!("{}: {e}", tmp.0.display()))?;
    Ok(Some((tmp, why)))
}

/// A file in the temporary directory, removed when dropped.
struct TempFile(PathBuf);

impl TempFile {
    fn new(ext: &str) -> Result<TempFile, String> {
        use std::sync::atomic::{AtomicU64, Ordering};
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let name = format!("thrust_allocator_replay_{}_{n}.{ext}", std::process::id());
        Ok(TempFile(std::env::temp_dir().join(name)))
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn read_sqlite(path: &Path, topic: &str, wanted_ty: &str) -> Result<FileRead, String> {
    use rusqlite::{Connection, OpenFlags};
    let shown = path.display();
    let short = short_sqlite(path)?;
    let open = short.as_ref().map_or(path, |(t, _)| t.0.as_path());
    let db = Connection::open_with_flags(
        open,
        OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(|e| format!("{shown}: {e}"))?;
    let not_bag = |e: rusqlite::Error| format!("{shown}: not a rosbag2 sqlite3 file ({e})");
    let mut out = FileRead::default();
    let mut wanted = None;
    {
        let mut q = db
            .prepare("SELECT id, name, type, serialization_format FROM topics")
            .map_err(not_bag)?;
        let rows = q
            .query_map([], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, String>(3)?,
                ))
            })
            .map_err(not_bag)?;
        for row in rows {
            let (id, name, ty, format) = row.map_err(not_bag)?;
            let ty = if format == "cdr" {
                ty
            } else {
                format!("{ty} in {format}")
            };
            let count: u64 = db
                .query_row(
                    "SELECT COUNT(*) FROM messages WHERE topic_id = ?1",
                    [id],
                    |r| r.get::<_, i64>(0),
                )
                .map_or(0, |n| n.max(0) as u64);
            if name == topic && ty == wanted_ty {
                wanted = Some(id);
            }
            out.topics.insert(name, (ty, count));
        }
    }
    let Some(id) = wanted else {
        return Ok(out);
    };
    let short = short.map(|(_, why)| why);
    // By row id (insertion order: the bag's order), which sqlite streams, so a damaged
    // page ends the read there instead of before the first row.
    let mut q = db
        .prepare("SELECT timestamp, data FROM messages WHERE topic_id = ?1 ORDER BY id")
        .map_err(not_bag)?;
    let mut rows = q.query([id]).map_err(not_bag)?;
    loop {
        match rows.next() {
            Ok(Some(r)) => {
                let t: Result<(i64, Vec<u8>), _> = (|| Ok((r.get(0)?, r.get(1)?)))();
                match t {
                    Ok((t, data)) => out.messages.push(Raw {
                        receive_ns: t.max(0) as u64,
                        data,
                    }),
                    Err(e) => {
                        let e: rusqlite::Error = e;
                        out.truncated = Some(stopped(&out.messages, &e, short.as_deref()));
                        break;
                    }
                }
            }
            Ok(None) => {
                if let Some(why) = &short {
                    out.truncated = Some(format!(
                        "reading stopped after message {} of the topic: {why}",
                        out.messages.len()
                    ));
                }
                break;
            }
            Err(e) => {
                out.truncated = Some(stopped(&out.messages, &e, short.as_deref()));
                break;
            }
        }
    }
    Ok(out)
}

fn stopped(read: &[Raw], e: &rusqlite::Error, short: Option<&str>) -> String {
    let e = match short {
        Some(why) => format!("{e} ({why})"),
        None => e.to_string(),
    };
    match read.last() {
        Some(m) => format!(
            "reading stopped after message {} of the topic (timestamp {} ns): {e}",
            read.len(),
            m.receive_ns
        ),
        None => format!("reading stopped before the first message of the topic: {e}"),
    }
}
