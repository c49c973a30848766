//! Reading logs back, independently of how they were written: the `mcap` crate reads the records, and every
//! message is decoded with the schema embedded in the file (protobuf file descriptor sets, decoded by
//! `prost-reflect`), never with wholearm's own types. Each message keeps its bytes too, so that a reader of one of
//! Foxglove's well-known messages (the scene's `foxglove.SceneUpdate`) can decode it straight into the SDK's type
//! ([`Decoded::decode`], the schema's name checked) rather than walk its fields by name.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, ReflectMessage, Value};

/// Why a log could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    /// The file could not be read.
    #[error("{path}: cannot read: {error}")]
    Io {
        /// The file.
        path: String,
        /// The OS error (in the message, not a separate cause, so that it is said once).
        error: std::io::Error,
    },
    /// The file is not MCAP, or a record could not be parsed.
    #[error("{path}: not a readable MCAP file: {message}")]
    Mcap {
        /// The file.
        path: String,
        /// What the reader says.
        message: String,
    },
    /// A message does not decode with its channel's schema.
    #[error("{path}: message on {topic} does not decode with schema {schema}: {message}")]
    Decode {
        /// The file.
        path: String,
        /// The channel.
        topic: String,
        /// The schema's name.
        schema: String,
        /// What the decoder says.
        message: String,
    },
}

/// One decoded message.
#[derive(Clone, Debug)]
pub struct Decoded {
    /// The channel's topic.
    pub topic: String,
    /// The schema's name.
    pub schema: String,
    /// The schema's encoding (e.g. `protobuf`).
    pub schema_encoding: String,
    /// The message encoding (e.g. `protobuf`).
    pub message_encoding: String,
    /// Log time, ns.
    pub log_time: u64,
    /// The decoded message.
    pub message: DynamicMessage,
    /// The message as the file holds it, encoded with its schema (for [`Decoded::decode`]).
    pub data: Vec<u8>,
}

impl Decoded {
    /// A field as f64 (numbers of any width), if present.
    pub fn f64(&self, field: &str) -> Option<f64> {
        number(&*self.message.get_field_by_name(field)?)
    }

    /// A string field, if present.
    pub fn str(&self, field: &str) -> Option<String> {
        self.message.get_field_by_name(field).and_then(|v| v.as_str().map(str::to_string))
    }

    /// The message decoded as `T` (one of Foxglove's well-known messages, `foxglove::messages`), straight from its
    /// bytes, if its schema is `T`'s; else, or if the bytes are not one, an error saying why.
    pub fn decode<T: foxglove::Decode + foxglove::Encode>(&self) -> Result<T, String> {
        let name = T::get_schema().map(|s| s.name).unwrap_or_default();
        if self.schema != name {
            return Err(format!("its schema is {}, not {name}", self.schema));
        }
        T::decode(self.data.as_slice()).map_err(|e| e.to_string())
    }

    /// A repeated number field as f64s.
    pub fn f64s(&self, field: &str) -> Vec<f64> {
        self.message
            .get_field_by_name(field)
            .and_then(|v| v.as_list().map(|l| l.iter().filter_map(number).collect()))
            .unwrap_or_default()
    }
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::F64(x) => Some(*x),
        Value::F32(x) => Some(f64::from(*x)),
        Value::U32(x) => Some(f64::from(*x)),
        Value::I32(x) => Some(f64::from(*x)),
        Value::U64(x) => Some(*x as f64),
        Value::I64(x) => Some(*x as f64),
        Value::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

/// How reading a log ended: what [`stream`] reports once every message has been handed out.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ending {
    /// Whether the file had its summary section (it was finished); a killed writer leaves none.
    pub finished: bool,
    /// If reading stopped early (a truncated file), why.
    pub truncated: Option<String>,
    /// File size, bytes.
    pub bytes: u64,
}

/// A whole log, decoded (every message held at once: for small logs and tests; reviews use [`stream`]).
#[derive(Clone, Debug, Default)]
pub struct Log {
    /// Every message, in file order.
    pub messages: Vec<Decoded>,
    /// Whether the file had its summary section (it was finished); a killed writer leaves none.
    pub finished: bool,
    /// If reading stopped early (a truncated file), why.
    pub truncated: Option<String>,
    /// File size, bytes.
    pub bytes: u64,
}

impl Log {
    /// The messages of one topic.
    pub fn topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a Decoded> + 'a {
        self.messages.iter().filter(move |m| m.topic == topic)
    }
}

/// The longest record (a chunk decompressed) a log of `bytes` may hold: a hundred times the file (our chunks
/// compress a few times at most), at least 256 MiB, at most 4 GiB.
fn record_length_limit(bytes: u64) -> usize {
    let limit = bytes.saturating_mul(100).clamp(256 << 20, 4 << 30);
    usize::try_from(limit).unwrap_or(usize::MAX)
}

/// Deepest nesting of messages `columns` flattens (a schema may contain itself).
const MAX_DEPTH: usize = 8;

/// One topic of a log as columns: a value per message for every numeric and string field (nested messages
/// flattened into dotted names, `timestamp.sec`), and the repeated numeric fields as one list per message. What
/// a reader in another language wants (the Python package turns each column into a numpy array).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Columns {
    /// The topic.
    pub topic: String,
    /// Log time of each message, ns.
    pub log_time: Vec<u64>,
    /// Numeric fields (flags as 0 or 1), one value per message.
    pub numbers: BTreeMap<String, Vec<f64>>,
    /// Repeated numeric fields, one list per message.
    pub lists: BTreeMap<String, Vec<Vec<f64>>>,
    /// Repeated string fields, one list per message.
    pub string_lists: BTreeMap<String, Vec<Vec<String>>>,
    /// String and enum fields (enums by their value's name), one per message.
    pub strings: BTreeMap<String, Vec<String>>,
    /// How reading ended (a truncated file yields the messages before the cut).
    pub ending: Ending,
}

/// The columns of `topic` in the log at `path` (streamed: memory holds the columns, not the file).
pub fn columns(path: &Path, topic: &str) -> Result<Columns, ReadError> {
    let mut out = Columns { topic: topic.to_string(), ..Columns::default() };
    out.ending = stream(path, |m| {
        if m.topic == topic {
            out.log_time.push(m.log_time);
            flatten("", &m.message, 0, &mut out);
        }
    })?;
    Ok(out)
}

fn flatten(prefix: &str, message: &DynamicMessage, depth: usize, out: &mut Columns) {
    use prost_reflect::Kind;
    for field in message.descriptor().fields() {
        let name = if prefix.is_empty() { field.name().to_string() } else { format!("{prefix}.{}", field.name()) };
        let value = message.get_field(&field);
        match &*value {
            // Nested messages are flattened set or not (an unset one reads as its defaults, so every message
            // has the same columns), but only so deep: a schema that contains itself would recurse without end.
            Value::Message(inner) => {
                if depth < MAX_DEPTH {
                    flatten(&name, inner, depth + 1, out);
                }
            }
            // One row per message whatever its items (an empty list is still a row), by the field's kind.
            Value::List(items) => match field.kind() {
                Kind::String => {
                    let texts = items.iter().filter_map(|v| v.as_str().map(str::to_string)).collect();
                    out.string_lists.entry(name).or_default().push(texts);
                }
                Kind::Message(_) | Kind::Bytes => {}
                _ => {
                    let numbers = items.iter().map(|v| number(v).unwrap_or(f64::NAN)).collect();
                    out.lists.entry(name).or_default().push(numbers);
                }
            },
            Value::String(s) => out.strings.entry(name).or_default().push(s.clone()),
            Value::EnumNumber(k) => {
                let text = field
                    .kind()
                    .as_enum()
                    .and_then(|e| e.get_value(*k))
                    .map_or_else(|| k.to_string(), |v| v.name().to_string());
                out.strings.entry(name).or_default().push(text);
            }
            v => {
                if let Some(x) = number(v) {
                    out.numbers.entry(name).or_default().push(x);
                }
            }
        }
    }
}

/// Per topic of a log: its schema's name and its number of messages.
pub type Topics = BTreeMap<String, (String, usize)>;

/// The topics of the log at `path`, and how reading it ended.
pub fn topics(path: &Path) -> Result<(Topics, Ending), ReadError> {
    let mut out = Topics::new();
    let ending = stream(path, |m| out.entry(m.topic).or_insert_with(|| (m.schema, 0)).1 += 1)?;
    Ok((out, ending))
}

/// Reads and decodes a whole log into memory (see [`stream`], which this collects).
pub fn read(path: &Path) -> Result<Log, ReadError> {
    let mut messages = Vec::new();
    let end = stream(path, |m| messages.push(m))?;
    Ok(Log { messages, finished: end.finished, truncated: end.truncated, bytes: end.bytes })
}

/// Reads a log from the file, decodes each message in file order and hands it to `each`, one at a time: the
/// reader holds one chunk of the file and one message, never the whole file, so memory does not grow with the
/// log. A file cut short (a killed process) yields the messages before the cut, with [`Ending::truncated`] set; a
/// file that is not MCAP at all is an error.
pub fn stream(path: &Path, mut each: impl FnMut(Decoded)) -> Result<Ending, ReadError> {
    use std::io::{Read, Seek};
    let p = path.display().to_string();
    let io = |error: std::io::Error| ReadError::Io { path: p.clone(), error };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let bytes = file.metadata().map_err(io)?.len();
    // The stream reader reports a missing magic only as its first item: check it here, so that a file that is not
    // MCAP is an error rather than an empty, "truncated" log.
    let mut magic = [0u8; 8];
    let starts = file.read_exact(&mut magic).is_ok() && magic.as_slice() == mcap::MAGIC;
    if !starts {
        return Err(ReadError::Mcap {
            path: p,
            message: "not an MCAP file (it does not start with the MCAP magic)".into(),
        });
    }
    let finished = has_summary(&mut file, bytes);
    file.rewind().map_err(io)?;
    let mut descriptors: HashMap<(u16, String), MessageDescriptor> = HashMap::new();
    let mut truncated = None;
    // A record's length is bounded, so a corrupt length field is an error, not an allocation of that size.
    let options = mcap::sans_io::LinearReaderOptions::default().with_record_length_limit(record_length_limit(bytes));
    for m in mcap::io::MessageReader::new_with_options(std::io::BufReader::new(file), options) {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                truncated = Some(e.to_string());
                break;
            }
        };
        let Some(schema) = m.channel.schema.as_ref() else {
            return Err(ReadError::Decode {
                path: p,
                topic: m.channel.topic.clone(),
                schema: "(none)".into(),
                message: "the channel has no schema".into(),
            });
        };
        let err = |message: String| ReadError::Decode {
            path: p.clone(),
            topic: m.channel.topic.clone(),
            schema: schema.name.clone(),
            message,
        };
        if schema.encoding != "protobuf" || m.channel.message_encoding != "protobuf" {
            return Err(err(format!("unexpected encodings {} / {}", schema.encoding, m.channel.message_encoding)));
        }
        let key = (schema.id, schema.name.clone());
        if !descriptors.contains_key(&key) {
            let pool = DescriptorPool::decode(schema.data.as_ref()).map_err(|e| err(e.to_string()))?;
            let desc = pool.get_message_by_name(&schema.name).ok_or_else(|| err("schema names no message".into()))?;
            descriptors.insert(key.clone(), desc);
        }
        let desc = descriptors[&key].clone();
        let message = DynamicMessage::decode(desc, m.data.as_ref()).map_err(|e| err(e.to_string()))?;
        debug_assert_eq!(message.descriptor().full_name(), schema.name);
        each(Decoded {
            topic: m.channel.topic.clone(),
            schema: schema.name.clone(),
            schema_encoding: schema.encoding.clone(),
            message_encoding: m.channel.message_encoding.clone(),
            log_time: m.log_time,
            message,
            data: m.data.into_owned(),
        });
    }
    Ok(Ending { finished, truncated, bytes })
}

/// Whether the file has a readable summary section (it was finished), read from its end (the footer and the
/// summary only, seeking, not the data).
fn has_summary(file: &mut std::fs::File, bytes: u64) -> bool {
    use mcap::sans_io::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
    use std::io::{Read, Seek};
    let mut reader = SummaryReader::new_with_options(SummaryReaderOptions::default().with_file_size(bytes));
    while let Some(event) = reader.next_event() {
        match event {
            Ok(SummaryReadEvent::ReadRequest(n)) => match file.read(reader.insert(n)) {
                Ok(read) => reader.notify_read(read),
                Err(_) => return false,
            },
            Ok(SummaryReadEvent::SeekRequest(to)) => match file.seek(to) {
                Ok(pos) => reader.notify_seeked(pos),
                Err(_) => return false,
            },
            Err(_) => return false,
        }
    }
    reader.finish().is_some()
}

/// A message as [`stream`] hands it out, made in memory: `message` encoded with its type's schema and decoded
/// back with it (for the tests of what reads messages).
#[cfg(test)]
pub(crate) fn decoded<T: foxglove::Encode>(topic: &str, log_time: u64, message: &T) -> Decoded {
    thread_local! {
        /// Each schema's message, decoded once (as `stream` does).
        static DESCRIPTORS: std::cell::RefCell<HashMap<String, MessageDescriptor>> = Default::default();
    }
    let schema = T::get_schema().expect("a protobuf schema");
    let descriptor = DESCRIPTORS.with_borrow_mut(|known| {
        let pool = || DescriptorPool::decode(schema.data.as_ref()).expect("the schema decodes");
        let descriptor = || pool().get_message_by_name(&schema.name).expect("the schema names its message");
        known.entry(schema.name.to_string()).or_insert_with(descriptor).clone()
    });
    let mut bytes = Vec::new();
    message.encode(&mut bytes).expect("the message encodes");
    Decoded {
        topic: topic.into(),
        schema: schema.name.to_string(),
        schema_encoding: "protobuf".into(),
        message_encoding: "protobuf".into(),
        log_time,
        message: DynamicMessage::decode(descriptor, bytes.as_slice()).expect("the message decodes"),
        data: bytes,
    }
}
