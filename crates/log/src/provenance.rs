//! What produced a run, in its log: one MCAP metadata record named [`METADATA`] (the build, the files' paths, the
//! family instance and its drawn values, the seeds, the resolved controller configuration) and the scenario and
//! robot files' text as attachments ([`SCENARIO`], [`ROBOT`], and for a family instance [`INSTANCE`]: the scenario
//! as it ran). Both are written first, before any message, so that a log cut short by a killed process still has
//! them; Foxglove lists them in its metadata and attachments panels. [`read`] gets them back for `wholearm run
//! --from LOG`.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

use wholearm_outcome::Provenance;

use crate::read::ReadError;

/// The metadata record's name.
pub const METADATA: &str = "wholearm";
/// The attachment holding the scenario file's text.
pub const SCENARIO: &str = "scenario.toml";
/// The attachment holding the robot file's text.
pub const ROBOT: &str = "robot.toml";
/// The attachment holding a family instance as it ran (drawn values in place, no `[family]`).
pub const INSTANCE: &str = "instance.toml";

/// Most bytes of a log [`read`] reads: the three attachments at the input-file bound each and a margin for the
/// records before them, so reading the provenance of a long log costs no more than that of a short one.
const FRONT_BYTES: u64 = 3 * wholearm_core::file::MAX_FILE_BYTES + 1024 * 1024;

/// The metadata record's fields: every [`Provenance`] field but the texts (which are attachments), lists and maps
/// as JSON.
pub fn metadata(p: &Provenance) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("version".into(), p.version.clone());
    m.insert("commit".into(), p.commit.clone());
    m.insert("scenario_file".into(), p.scenario_file.clone());
    m.insert("robot_file".into(), p.robot_file.clone());
    if let Some(f) = &p.family {
        m.insert("family".into(), f.clone());
    }
    if let Some(k) = p.instance {
        m.insert("instance".into(), k.to_string());
    }
    m.insert("drawn".into(), json(&p.drawn));
    m.insert("seeds".into(), json(&p.seeds));
    m.insert("controller".into(), p.controller.clone());
    m
}

/// The attachments: (name, text), the instance's only for a family instance.
pub fn attachments(p: &Provenance) -> Vec<(&'static str, &str)> {
    let mut a = vec![(SCENARIO, p.scenario_text.as_str()), (ROBOT, p.robot_text.as_str())];
    if let Some(t) = &p.instance_toml {
        a.push((INSTANCE, t.as_str()));
    }
    a
}

/// Writes the provenance into an open log at log time `ns`.
pub fn write<W: std::io::Write + std::io::Seek + Send + 'static>(
    handle: &foxglove::McapWriterHandle<W>,
    p: &Provenance,
    ns: u64,
) -> Result<(), foxglove::FoxgloveError> {
    handle.write_metadata(METADATA, metadata(p))?;
    for (name, text) in attachments(p) {
        handle.attach(&foxglove::McapAttachment {
            log_time: ns,
            create_time: ns,
            name: name.to_string(),
            media_type: "application/toml".to_string(),
            data: Cow::Borrowed(text.as_bytes()),
        })?;
    }
    Ok(())
}

/// Reads a log's provenance back: its metadata record and attachments (a log cut short included: they come first).
/// An error names the file and what is missing (a log written before provenance was recorded has neither).
pub fn read(path: &Path) -> Result<Provenance, ReadError> {
    let p = path.display().to_string();
    // They are at the front: read at most the three texts' bound and a margin, however long the log.
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(FRONT_BYTES).read_to_end(&mut bytes))
        .map_err(|error| ReadError::Io { path: p.clone(), error })?;
    let bad = |message: String| ReadError::Mcap { path: p.clone(), message };
    let reader = mcap::read::LinearReader::new(&bytes).map_err(|e| bad(e.to_string()))?;
    let mut fields = None;
    let mut texts: BTreeMap<String, String> = BTreeMap::new();
    for record in reader {
        // A log cut short ends in a broken record: what came before it is all there is.
        let Ok(record) = record else { break };
        match record {
            mcap::records::Record::Metadata(m) if m.name == METADATA => fields = Some(m.metadata),
            mcap::records::Record::Attachment { header, data, .. } => {
                let text = String::from_utf8(data.into_owned())
                    .map_err(|_| bad(format!("attachment {} is not UTF-8 text", header.name)))?;
                texts.insert(header.name, text);
            }
            // The messages begin: everything written first has been seen.
            mcap::records::Record::Chunk { .. } | mcap::records::Record::Message { .. }
                if fields.as_ref().is_some_and(|f| !f.contains_key("instance") || texts.contains_key(INSTANCE))
                    && texts.contains_key(SCENARIO)
                    && texts.contains_key(ROBOT) =>
            {
                break;
            }
            _ => {}
        }
    }
    let missing = |what: &str| {
        bad(format!("records no {what}: it was written by a wholearm without provenance in its logs (run it again)"))
    };
    let fields = fields.ok_or_else(|| missing(&format!("'{METADATA}' metadata record")))?;
    let field = |name: &str| fields.get(name).cloned().ok_or_else(|| missing(&format!("'{name}' in its metadata")));
    let text = |name: &str| texts.get(name).cloned().ok_or_else(|| missing(&format!("attachment {name}")));
    let parsed = |name: &str, value: &str| bad(format!("metadata field {name} = {value:?} does not parse"));
    let drawn_text = field("drawn")?;
    let seeds_text = field("seeds")?;
    Ok(Provenance {
        version: field("version")?,
        commit: field("commit")?,
        scenario_file: field("scenario_file")?,
        scenario_text: text(SCENARIO)?,
        robot_file: field("robot_file")?,
        robot_text: text(ROBOT)?,
        family: fields.get("family").cloned(),
        instance: match fields.get("instance") {
            Some(k) => Some(k.parse().map_err(|_| parsed("instance", k))?),
            None => None,
        },
        drawn: serde_json::from_str(&drawn_text).map_err(|_| parsed("drawn", &drawn_text))?,
        seeds: serde_json::from_str(&seeds_text).map_err(|_| parsed("seeds", &seeds_text))?,
        instance_toml: texts.get(INSTANCE).cloned(),
        controller: field("controller")?,
    })
}

/// A value as JSON text (the metadata's lists and maps; plain data, so it always serialises).
fn json(v: &impl serde::Serialize) -> String {
    serde_json::to_string(v).unwrap_or_default()
}
