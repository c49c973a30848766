//! What a review draws of the scene, gathered while the log streams: the scene at the first 3-D frame of each new
//! phase, the last frame, and the animation's frames, never the messages.
//!
//! A 3-D frame is the `/scene/*` messages that follow a tick's state (the writer logs the arm, the objects and the
//! targets of a frame after its tick's `/controller/state`): it is complete when the next state comes, or the log
//! ends, and is then the scene of that tick's time and phase. The animation keeps every `stride`-th frame, the
//! stride doubling (every other kept frame dropped) whenever [`GIF_FRAMES`] − 1 are kept and another is due, as the
//! writer's tip path does: the frames kept are always spread evenly over the whole run so far, and a run of any
//! length gives at most [`GIF_FRAMES`] with the last. The scenes kept share the entities that did not change.

use std::path::{Path, PathBuf};

use super::Scene;
use super::picture::{self, Caption};
use crate::messages::{result, state, topic};
use crate::read::{Decoded, stream};
use crate::review::{Figures, ReviewError, overview_plot};

/// The most frames the animation (`run.gif`) has.
pub const GIF_FRAMES: usize = 100;
/// The most phases pictured (`scene-NN-<phase>.png`; the final state is one more): later phase changes are not.
pub const MAX_PHASE_PICTURES: usize = 98;
/// How long the animation lasts, about, ms (each frame between 50 and 500 ms).
const GIF_MS: u32 = 6_000;

/// A scene to draw, with its tick's time and phase.
#[derive(Clone, Debug)]
struct Snapshot {
    scene: Scene,
    t: f64,
    phase: String,
}

/// Items numbered 0, 1, 2, … kept at a stride that doubles when `cap` are kept and another is due: those kept
/// are the items whose number is a multiple of the stride.
#[derive(Clone, Debug)]
struct Sampler<T> {
    kept: Vec<(u64, T)>,
    stride: u64,
    cap: usize,
}

impl<T> Sampler<T> {
    fn new(cap: usize) -> Sampler<T> {
        Sampler { kept: Vec::new(), stride: 1, cap: cap.max(2) }
    }

    /// Offers item `index` (one more than the last offered), made by `make` only if it is kept.
    fn offer(&mut self, index: u64, make: impl FnOnce() -> T) {
        if !index.is_multiple_of(self.stride) {
            return;
        }
        if self.kept.len() >= self.cap {
            let wider = 2 * self.stride;
            self.kept.retain(|(i, _)| i.is_multiple_of(wider));
            self.stride = wider;
            if !index.is_multiple_of(wider) {
                return;
            }
        }
        self.kept.push((index, make()));
    }
}

/// The scenes a review draws, gathered one message at a time ([`Pictures::add`]) and drawn by
/// [`Pictures::write`].
#[derive(Clone, Debug)]
pub struct Pictures {
    scene: Scene,
    /// The last state's time and phase.
    t: f64,
    phase: String,
    /// A 3-D frame (an `/scene/arm` message) came since the last state.
    pending: bool,
    /// 3-D frames completed.
    frames: u64,
    /// The scene at the first frame of each new phase, at most [`MAX_PHASE_PICTURES`].
    phases: Vec<Snapshot>,
    /// Phase changes after those.
    unpictured: usize,
    animation: Sampler<Snapshot>,
    last: Option<(u64, Snapshot)>,
    scenario: Option<String>,
    /// Scene messages that could not be read as `foxglove.SceneUpdate`: how many, and the first's topic and error.
    unreadable: (usize, Option<(String, String)>),
}

impl Default for Pictures {
    fn default() -> Pictures {
        Pictures {
            scene: Scene::default(),
            t: 0.0,
            phase: String::new(),
            pending: false,
            frames: 0,
            phases: Vec::new(),
            unpictured: 0,
            animation: Sampler::new(GIF_FRAMES - 1),
            last: None,
            scenario: None,
            unreadable: (0, None),
        }
    }
}

impl Pictures {
    /// Takes one message into account: the scene topics, the states (time and phase; each closes the frame
    /// before it) and the result (the scenario's name); others are ignored.
    pub fn add(&mut self, m: &Decoded) {
        if m.topic == topic::STATE {
            self.complete();
            self.t = m.f64(state::T).filter(|t| t.is_finite()).unwrap_or(self.t);
            self.phase = m.str(state::PHASE).unwrap_or_default();
            return;
        }
        if m.topic == topic::RESULT {
            self.scenario = m.str(result::SCENARIO).filter(|s| !s.is_empty());
            return;
        }
        match self.scene.add(m) {
            Ok(scene) => self.pending |= scene && m.topic == topic::ARM,
            Err(e) => {
                let first = self.unreadable.1.take().unwrap_or_else(|| (m.topic.clone(), e));
                self.unreadable = (self.unreadable.0 + 1, Some(first));
            }
        }
    }

    /// Closes the frame under way, if any: the scene now is the scene of the last state's tick.
    fn complete(&mut self) {
        if !std::mem::take(&mut self.pending) {
            return;
        }
        let s = Snapshot { scene: self.scene.clone(), t: self.t, phase: self.phase.clone() };
        if self.phases.last().is_none_or(|p| p.phase != s.phase) {
            if self.phases.len() < MAX_PHASE_PICTURES {
                self.phases.push(s.clone());
            } else {
                self.unpictured += 1;
            }
        }
        self.animation.offer(self.frames, || s.clone());
        self.last = Some((self.frames, s));
        self.frames += 1;
    }

    /// 3-D frames gathered.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The scene messages that could not be read as `foxglove.SceneUpdate` (they are left out of the pictures):
    /// how many, with the first one's topic and why, if any.
    pub fn unreadable(&self) -> Option<(usize, &str, &str)> {
        let (n, first) = &self.unreadable;
        first.as_ref().map(|(topic, e)| (*n, topic.as_str(), e.as_str()))
    }

    /// Phase changes not pictured, beyond [`MAX_PHASE_PICTURES`].
    pub fn unpictured(&self) -> usize {
        self.unpictured
    }

    /// The final state: the last frame, or the scene as the log left it if it has no frame (still a picture).
    fn last(&self) -> Snapshot {
        match &self.last {
            Some((_, s)) => s.clone(),
            None => Snapshot { scene: self.scene.clone(), t: self.t, phase: self.phase.clone() },
        }
    }

    /// The animation's frames: those kept, then the final state `last` unless it is the last of them.
    fn animation<'a>(&'a self, last: &'a Snapshot) -> Vec<&'a Snapshot> {
        let mut frames: Vec<&Snapshot> = self.animation.kept.iter().map(|(_, s)| s).collect();
        let last_kept = self.animation.kept.last().map(|(k, _)| *k);
        if self.last.as_ref().is_none_or(|(i, _)| last_kept != Some(*i)) {
            frames.push(last);
        }
        frames
    }

    /// Writes into `dir` a picture of three views (top, side, perspective) of the scene at the first 3-D frame of
    /// each phase, `scene-NN-<phase>.png` from 01, and of the final state as the last one, `scene-NN-final.png`;
    /// and the animation `run.gif` (the perspective view at up to [`GIF_FRAMES`] frames spread evenly over the
    /// run, the last frame the final state), lasting about six seconds. The files written, in that order.
    pub fn write(mut self, dir: &Path) -> Result<Vec<PathBuf>, ReviewError> {
        self.complete();
        std::fs::create_dir_all(dir).map_err(|error| ReviewError::Write { path: dir.display().to_string(), error })?;
        let scenario = self.scenario.clone().unwrap_or_else(|| "run".into());
        let last = self.last();
        let mut files = self.write_stills(dir, &scenario, &last)?;
        files.push(self.write_animation(dir, &scenario, &last)?);
        Ok(files)
    }

    /// The pictures of the phases and of the final state `last`.
    fn write_stills(&self, dir: &Path, scenario: &str, last: &Snapshot) -> Result<Vec<PathBuf>, ReviewError> {
        let stills = self.phases.iter().map(|s| (s, file_part(&s.phase))).chain([(last, "final".to_string())]);
        let mut files = Vec::new();
        for (k, (s, name)) in stills.enumerate() {
            let path = dir.join(format!("scene-{:02}-{name}.png", k + 1));
            picture::write_three_views(&path, &s.scene, &Caption { scenario, phase: &s.phase, t: s.t })?;
            files.push(path);
        }
        Ok(files)
    }

    /// The animation, its last frame the final state `last`.
    fn write_animation(&self, dir: &Path, scenario: &str, last: &Snapshot) -> Result<PathBuf, ReviewError> {
        let frames = self.animation(last);
        let path = dir.join("run.gif");
        let delay = (GIF_MS / frames.len().max(1) as u32).clamp(50, 500);
        let captions: Vec<(&Scene, Caption)> =
            frames.iter().map(|s| (&s.scene, Caption { scenario, phase: &s.phase, t: s.t })).collect();
        picture::write_gif(&path, picture::GIF_SIZE, delay, &captions)?;
        Ok(path)
    }
}

/// A phase's name as part of a file name: its first 40 characters, letters, digits, `-` and `_` kept, anything else
/// `_` ("phase" if empty).
fn file_part(phase: &str) -> String {
    let keep = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
    let part: String = phase.chars().take(40).map(|c| if keep(c) { c } else { '_' }).collect();
    if part.is_empty() { "phase".into() } else { part }
}

/// Reads a run's log once (streaming) for its overview plot ([`overview_plot`], written to `overview`) and the
/// picture of its final state (the scene as the log leaves it, for a sweep's [`super::contact_sheet`]); a scene
/// message that cannot be read is left out of the picture.
pub fn overview_and_tile(log: &Path, overview: &Path) -> Result<super::Canvas, ReviewError> {
    let mut figures = Figures::default();
    let mut scene = Scene::default();
    stream(log, |m| {
        figures.add(&m);
        let _unreadable_left_out = scene.add(&m);
    })?;
    overview_plot(&figures, overview)?;
    Ok(picture::tile(&scene))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::read::decoded;
    use crate::record::TickRecord;
    use foxglove::messages::SceneUpdate;
    use nalgebra::{Isometry3, Vector3};

    /// The sampler keeps, of items 0..n, every s-th from 0, s the smallest power of two that keeps at most `cap`:
    /// evenly spread over all of them, however many.
    #[test]
    fn the_sampler_keeps_an_even_spread_of_at_most_cap() {
        for n in [1u64, 2, 98, 99, 100, 150, 1000, 12_345] {
            let mut sampler = Sampler::new(99);
            for i in 0..n {
                sampler.offer(i, || i);
            }
            let s = (0..).map(|k| 1u64 << k).find(|s| n.div_ceil(*s) <= 99).unwrap();
            let kept: Vec<u64> = sampler.kept.iter().map(|(i, _)| *i).collect();
            assert_eq!(kept, (0..n).step_by(s as usize).collect::<Vec<_>>(), "{n} items");
            assert!(kept.iter().zip(&sampler.kept).all(|(i, (_, made))| i == made));
        }
    }

    /// The messages of `frames` ticks in the writer's order: each tick's state (its time and the phase of
    /// `phase_of`), then its 3-D frame (the arm, a straight body reaching further each frame).
    fn ticks(frames: usize, phase_of: impl Fn(usize) -> &'static str) -> Vec<crate::read::Decoded> {
        let mut out = Vec::new();
        for k in 0..frames {
            let t = 0.02 * k as f64;
            let state = crate::writer::controller_state(&TickRecord { t, phase: phase_of(k), ..Default::default() });
            out.push(decoded(topic::STATE, k as u64, &state));
            let points: Vec<Vector3<f64>> =
                (0..5).map(|i| Vector3::new(0.0, 0.0, 0.01 * (i * (k + 1)) as f64)).collect();
            let arm = crate::scene::body_entity(&Isometry3::identity(), &points, &[0; 5], &[0.02], 0);
            out.push(decoded(topic::ARM, k as u64, &SceneUpdate { deletions: vec![], entities: vec![arm] }));
        }
        out
    }

    /// A scene picture per phase, at the first frame of the phase (its tick's time), and the final state last;
    /// the animation has every frame of a short run, at its size, and decodes; a scene message of another schema
    /// is counted and left out.
    #[test]
    fn a_run_gives_a_picture_per_phase_the_final_state_and_its_animation() {
        let phases = ["reach", "reach", "reach", "wrap", "wrap", "lift", "lift", "lift", "lift"];
        let mut p = Pictures::default();
        for m in ticks(phases.len(), |k| phases[k]) {
            p.add(&m);
        }
        let state = crate::writer::controller_state(&TickRecord { t: 1.0, ..Default::default() });
        p.add(&decoded(topic::OBJECTS, 0, &state));
        let (n, topic, _) = p.unreadable().expect("one unreadable");
        assert_eq!((n, topic), (1, topic::OBJECTS));
        // The last frame is complete only at the end of the log.
        assert_eq!(p.frames(), 8);
        let dir = std::env::temp_dir().join(format!("wholearm-pictures-{}", std::process::id()));
        let firsts: Vec<(String, f64)> = {
            let mut q = p.clone();
            q.complete();
            q.phases.iter().map(|s| (s.phase.clone(), s.t)).collect()
        };
        assert_eq!(firsts, [("reach".to_string(), 0.0), ("wrap".into(), 0.06), ("lift".into(), 0.1)]);
        let files = p.write(&dir).unwrap();
        let names: Vec<String> = files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into()).collect();
        assert_eq!(
            names,
            ["scene-01-reach.png", "scene-02-wrap.png", "scene-03-lift.png", "scene-04-final.png", "run.gif"]
        );
        for f in &files[..4] {
            let png = image::open(f).unwrap();
            assert_eq!((png.width(), png.height()), picture::THREE_VIEWS, "{f:?}");
        }
        let mut gif = gif::DecodeOptions::new().read_info(std::fs::File::open(&files[4]).unwrap()).unwrap();
        assert_eq!((u32::from(gif.width()), u32::from(gif.height())), picture::GIF_SIZE);
        let mut frames = 0;
        while let Some(frame) = gif.read_next_frame().unwrap() {
            assert_eq!(frame.delay, 50, "6 s over 9 frames, in hundredths");
            frames += 1;
        }
        assert_eq!(frames, phases.len());
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A long run's animation is at most `GIF_FRAMES` frames, spread evenly from the first, the final state last.
    #[test]
    fn a_long_run_gives_at_most_gif_frames() {
        let mut p = Pictures::default();
        let n = 3_000;
        for m in ticks(n, |_| "hold") {
            p.add(&m);
        }
        p.complete();
        let last = p.last();
        let frames = p.animation(&last);
        // 3000 frames: every 32nd of them (94) and the last.
        assert_eq!(frames.len(), 94 + 1);
        assert!(frames.len() <= GIF_FRAMES);
        let times: Vec<f64> = frames.iter().map(|s| s.t).collect();
        for (k, t) in times[..94].iter().enumerate() {
            assert!((t - 0.02 * (32 * k) as f64).abs() < 1e-9, "frame {k} at {t}");
        }
        assert!((times[94] - 0.02 * (n - 1) as f64).abs() < 1e-9);
        assert_eq!(p.phases.len(), 1);
    }

    /// A log with no 3-D frame (nothing but states, or nothing at all) still gives its final picture and an
    /// animation of one frame.
    #[test]
    fn a_log_without_frames_still_gives_a_picture() {
        let mut p = Pictures::default();
        let state = crate::writer::controller_state(&TickRecord { t: 0.5, phase: "reach", ..Default::default() });
        p.add(&decoded(topic::STATE, 0, &state));
        let last = p.last();
        assert_eq!((p.animation(&last).len(), last.t, last.phase.as_str()), (1, 0.5, "reach"));
        let dir = std::env::temp_dir().join(format!("wholearm-pictures-empty-{}", std::process::id()));
        let files = p.write(&dir).unwrap();
        assert_eq!(files.len(), 2, "{files:?}");
        assert!(files[0].ends_with("scene-01-final.png") && files[1].ends_with("run.gif"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
