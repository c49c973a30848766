//! The frame around the views, drawn with plotters' bitmap backend as the review's plots are: the two
//! orthographic views with their axes in metres, the perspective view with a legend of what the scene holds, the
//! title (scenario, phase, time); the animation's frames; and a sweep's contact sheet. Text is drawn only where the
//! review found a font (`review::font`), as on its plots: without one, a picture has its views and no words.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::raster::{self, Canvas};
use super::view::Camera;
use super::{Bounds, Layer, Scene};
use crate::review::{ReviewError, draw, font};

/// The size of a picture of three views side by side, pixels.
pub const THREE_VIEWS: (u32, u32) = (1500, 500);
/// The size of the animation's frames (the perspective view), pixels.
pub const GIF_SIZE: (u32, u32) = (480, 360);
/// The size of a contact sheet's picture of one run, pixels.
pub const TILE: (u32, u32) = (200, 150);
/// The most tiles a row of a contact sheet holds.
const SHEET_COLUMNS: usize = 20;
/// The most tiles one contact sheet holds (20 × 20, a 4 160 × 3 800 picture): a larger sweep's sheet is paged.
pub const SHEET_TILES: usize = 400;
/// The height of a picture's title, and of the label above each view, pixels.
const TITLE_HEIGHT: u32 = 30;
const LABEL_HEIGHT: u32 = 20;
/// A contact sheet's tile: the frame in the verdict's colour around the picture, and the label under it, pixels.
const FRAME: u32 = 4;
const TILE_LABEL: u32 = 32;
/// The place of one run on a contact sheet, pixels: its framed picture and its label.
pub const SHEET_CELL: (u32, u32) = (TILE.0 + 2 * FRAME, TILE.1 + 2 * FRAME + TILE_LABEL);

/// What a picture's title says: the scenario, the phase and the time of the scene.
#[derive(Clone, Copy, Debug)]
pub struct Caption<'a> {
    /// The scenario's name ("run" if the log does not say).
    pub scenario: &'a str,
    /// The phase.
    pub phase: &'a str,
    /// Simulated time, s.
    pub t: f64,
}

impl Caption<'_> {
    fn text(&self) -> String {
        let phase = if self.phase.is_empty() { "no phase".to_string() } else { format!("phase {}", self.phase) };
        format!("{}: {phase}, t = {:.2} s", self.scenario, self.t)
    }
}

fn text_style(size: u32, colour: RGBColor) -> TextStyle<'static> {
    ("sans-serif", size).into_font().color(&colour)
}

/// Copies `canvas` into `area` at its upper left corner.
fn blit<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, canvas: &Canvas) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let size = (canvas.width(), canvas.height());
    let element = BitMapElement::with_ref((0, 0), size, canvas.rgb()).ok_or("the view's buffer is too small")?;
    area.draw(&element).map_err(|e| e.to_string())
}

/// The colour a layer's first primitive is drawn with, over white.
fn swatch(scene: &Scene, layer: Layer) -> Option<RGBColor> {
    let e = scene.entities().find(|e| e.layer == layer && !e.primitives.is_empty())?;
    let c = e.primitives[0].colour;
    let a = if layer.translucent() { c.a } else { 1.0 };
    let [r, g, b] = super::Colour { r: a * c.r + 1.0 - a, g: a * c.g + 1.0 - a, b: a * c.b + 1.0 - a, a: 1.0 }.rgb8();
    Some(RGBColor(r, g, b))
}

/// The legend: a swatch and the name of each layer the scene has, in the upper left corner of `area`.
fn legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, scene: &Scene) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let layers = scene.layers();
    if layers.is_empty() {
        return Ok(());
    }
    let row = 16;
    let height = row * layers.len() as i32 + 6;
    area.draw(&Rectangle::new([(4, 4), (150, 4 + height)], WHITE.mix(0.8).filled())).map_err(|e| e.to_string())?;
    for (i, layer) in layers.iter().enumerate() {
        let y = 8 + row * i as i32;
        let colour = swatch(scene, *layer).unwrap_or(RGBColor(128, 128, 128));
        area.draw(&Rectangle::new([(8, y + 2), (20, y + 12)], colour.filled())).map_err(|e| e.to_string())?;
        area.draw_text(layer.name(), &text_style(12, BLACK), (26, y)).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// A view's label above it (when there is a font), and the rest of the area.
fn labelled<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, label: &str) -> Result<DrawingArea<DB, Shift>, String>
where
    DB::ErrorType: 'static,
{
    let (top, rest) = area.split_vertically(LABEL_HEIGHT);
    if font() {
        top.draw_text(label, &text_style(14, RGBColor(60, 60, 60)), (10, 3)).map_err(|e| e.to_string())?;
    }
    Ok(rest)
}

/// The chart of an orthographic view in `area`: its margin and the areas of its axes' labels (none without a font).
fn chart<'a, DB: DrawingBackend>(area: &'a DrawingArea<DB, Shift>) -> ChartBuilder<'a, 'a, DB> {
    let text = font();
    let mut builder = ChartBuilder::on(area);
    builder.margin(8).x_label_area_size(if text { 36 } else { 4 }).y_label_area_size(if text { 52 } else { 4 });
    builder
}

/// The orthographic views of `scene` (top x–y, side x–z), each in its area with its axes, at one scale.
fn orthographic<DB: DrawingBackend>(
    areas: [&DrawingArea<DB, Shift>; 2],
    scene: &Scene,
    bounds: &Bounds,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let sized = chart(areas[0]).build_cartesian_2d(0.0..1.0, 0.0..1.0).map_err(|e| err(&e))?;
    let cameras = Camera::orthographic(bounds, sized.plotting_area().dim_in_pixel());
    drop(sized);
    for ((area, camera), vertical) in areas.into_iter().zip(&cameras).zip(["y (m)", "z (m)"]) {
        let Some([x, y]) = camera.spans() else { continue };
        let mut c = chart(area).build_cartesian_2d(x.0..x.1, y.0..y.1).map_err(|e| err(&e))?;
        blit(&c.plotting_area().strip_coord_spec(), &raster::render(scene, bounds, camera))?;
        let mut mesh = c.configure_mesh();
        mesh.disable_mesh();
        if font() {
            mesh.x_desc("x (m)").y_desc(vertical).label_style(("sans-serif", 12)).x_labels(6).y_labels(6);
        } else {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw().map_err(|e| err(&e))?;
    }
    Ok(())
}

/// The perspective view of `scene` filling `area`, with the legend.
fn perspective<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, scene: &Scene, bounds: &Bounds) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let camera = Camera::perspective(bounds, area.dim_in_pixel());
    blit(area, &raster::render(scene, bounds, &camera))?;
    if font() { legend(area, scene) } else { Ok(()) }
}

/// The title strip at the top of `area` (when there is a font), and the rest.
fn titled<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &Caption,
) -> Result<DrawingArea<DB, Shift>, String>
where
    DB::ErrorType: 'static,
{
    area.fill(&WHITE).map_err(|e| e.to_string())?;
    let (top, rest) = area.split_vertically(TITLE_HEIGHT);
    if font() {
        top.draw_text(&caption.text(), &text_style(18, BLACK), (10, 6)).map_err(|e| e.to_string())?;
    }
    Ok(rest)
}

/// The three views of `scene` side by side under its title: top, side, perspective.
pub fn three_views<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scene: &Scene,
    caption: &Caption,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let body = titled(area, caption)?;
    let bounds = scene.bounds();
    let panels = body.split_evenly((1, 3));
    let top = labelled(&panels[0], "top (x–y)")?;
    let side = labelled(&panels[1], "side (x–z)")?;
    orthographic([&top, &side], scene, &bounds)?;
    let view = labelled(&panels[2], "perspective")?;
    perspective(&view.margin(8, 8, 8, 8), scene, &bounds)
}

/// Writes the three views of `scene` as a PNG of [`THREE_VIEWS`].
pub fn write_three_views(path: &std::path::Path, scene: &Scene, caption: &Caption) -> Result<(), ReviewError> {
    draw(path, THREE_VIEWS, |root| three_views(root, scene, caption))
}

/// One frame of the animation: the perspective view of `scene`, fitted to `bounds`, under its title.
pub fn frame<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scene: &Scene,
    bounds: &Bounds,
    caption: &Caption,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let body = titled(area, caption)?;
    perspective(&body, scene, bounds)
}

/// Writes the animation: a GIF of `size` with a frame a scene, each its perspective view under its caption,
/// shown `delay` ms; one camera for all, fitted to the bounds of every frame's scene (the view holds still while
/// the arm moves).
pub fn write_gif(
    path: &std::path::Path,
    size: (u32, u32),
    delay: u32,
    frames: &[(&Scene, Caption)],
) -> Result<(), ReviewError> {
    let err = |message: String| ReviewError::Plot { path: path.display().to_string(), message };
    let bounds = frames.iter().map(|(s, _)| s.bounds()).reduce(|a, b| a.union(&b)).unwrap_or_default();
    let root = BitMapBackend::gif(path, size, delay).map_err(|e| err(e.to_string()))?.into_drawing_area();
    for (scene, caption) in frames {
        frame(&root, scene, &bounds, caption).map_err(err)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(())
}

/// The picture of a contact sheet's tile: the perspective view of `scene`, [`TILE`] large, without text.
pub fn tile(scene: &Scene) -> Canvas {
    let bounds = scene.bounds();
    raster::render(scene, &bounds, &Camera::perspective(&bounds, TILE))
}

/// How a run ended, as a contact sheet colours it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// It passed, as expected: green.
    Pass,
    /// It failed, or ended otherwise than expected (an unexpected pass, an interruption, an error): red.
    Fail,
    /// It failed as expected, or its planner could not do the task: grey.
    Expected,
}

impl Verdict {
    /// The verdict of a run from its text (a sweep's `RunLine::verdict`) and whether it was unexpected.
    pub fn of(verdict: &str, unexpected: bool) -> Verdict {
        if verdict == "expected failure" || verdict.contains("cannot do:") {
            Verdict::Expected
        } else if verdict == "pass" && !unexpected {
            Verdict::Pass
        } else {
            Verdict::Fail
        }
    }

    /// Its colour.
    pub fn colour(self) -> RGBColor {
        match self {
            Verdict::Pass => RGBColor(40, 160, 60),
            Verdict::Fail => RGBColor(210, 40, 40),
            Verdict::Expected => RGBColor(150, 150, 150),
        }
    }
}

/// One run on a contact sheet.
#[derive(Clone, Debug)]
pub struct SheetTile {
    /// The scenario's name.
    pub name: String,
    /// Its verdict's text.
    pub verdict: String,
    /// How it is coloured.
    pub colour: Verdict,
    /// The picture of its final state ([`tile`]), or `None`: the run has no log.
    pub picture: Option<Canvas>,
}

/// The size of a contact sheet of `n` tiles, pixels, and its number of columns.
fn sheet_size(n: usize) -> ((u32, u32), usize) {
    let columns = ((n as f64).sqrt().ceil() as usize).clamp(1, SHEET_COLUMNS);
    let rows = n.div_ceil(columns).max(1);
    ((SHEET_CELL.0 * columns as u32, SHEET_CELL.1 * rows as u32), columns)
}

/// Draws the contact sheet of `tiles` on `root` (of [`sheet_size`]): a grid, row by row, of each run's picture in a
/// frame of its verdict's colour, its name and verdict under it; a run without a picture gets a grey tile saying
/// it has no log.
fn sheet<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, tiles: &[SheetTile], columns: usize) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(err)?;
    let cell = SHEET_CELL;
    for (i, t) in tiles.iter().enumerate() {
        let (x, y) = ((i % columns) as u32 * cell.0, (i / columns) as u32 * cell.1);
        let at = |dx: u32, dy: u32| ((x + dx) as i32, (y + dy) as i32);
        let frame = [at(0, 0), at(TILE.0 + 2 * FRAME, TILE.1 + 2 * FRAME)];
        root.draw(&Rectangle::new(frame, t.colour.colour().filled())).map_err(err)?;
        let inner = root.clone().shrink(at(FRAME, FRAME), TILE);
        match &t.picture {
            Some(p) => blit(&inner, p)?,
            None => {
                inner.fill(&RGBColor(225, 225, 225)).map_err(err)?;
                let (w, h) = (TILE.0 as i32, TILE.1 as i32);
                let cross = RGBColor(190, 190, 190).stroke_width(2);
                for line in [[(0, 0), (w, h)], [(0, h), (w, 0)]] {
                    inner.draw(&PathElement::new(line.to_vec(), cross)).map_err(err)?;
                }
                if font() {
                    inner
                        .draw_text("no log", &text_style(16, RGBColor(90, 90, 90)), (w / 2 - 22, h / 2 - 8))
                        .map_err(err)?;
                }
            }
        }
        if font() {
            let label = root.clone().shrink(at(2, TILE.1 + 2 * FRAME), (cell.0 - 4, TILE_LABEL));
            let (name, verdict) = (text_style(11, BLACK), text_style(11, t.colour.colour()));
            label.draw_text(&fitted(&label, &t.name, &name, Keep::End), &name, (0, 2)).map_err(err)?;
            label.draw_text(&fitted(&label, &t.verdict, &verdict, Keep::Start), &verdict, (0, 16)).map_err(err)?;
        }
    }
    Ok(())
}

/// Which end of a text [`fitted`] keeps.
#[derive(Clone, Copy)]
enum Keep {
    /// The start (a verdict: what it is comes first).
    Start,
    /// The end (a scenario's name: a family instance's number is last).
    End,
}

/// `text`, shortened with an ellipsis at the other end than `keep` until it fits the width of `area` in `style`.
fn fitted<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, text: &str, style: &TextStyle, keep: Keep) -> String {
    let width = area.dim_in_pixel().0;
    let fits = |t: &str| area.estimate_text_size(t, style).is_ok_and(|(w, _)| w <= width);
    let chars: Vec<char> = text.chars().collect();
    (0..chars.len())
        .map(|cut| match keep {
            _ if cut == 0 => text.to_string(),
            Keep::Start => chars[..chars.len() - cut].iter().collect::<String>() + "…",
            Keep::End => "…".to_string() + &chars[cut..].iter().collect::<String>(),
        })
        .find(|t| fits(t))
        .unwrap_or_default()
}

/// Writes a contact sheet of `tiles` (in a grid of at most 20 columns, each tile [`TILE`] large in its verdict's
/// frame with its name and verdict under it) as a PNG.
pub fn contact_sheet(path: &std::path::Path, tiles: &[SheetTile]) -> Result<(), ReviewError> {
    let (size, columns) = sheet_size(tiles.len());
    draw(path, size, |root| sheet(root, tiles, columns))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{color, shape_entity};
    use foxglove::messages::SceneUpdate;
    use nalgebra::Isometry3;
    use wholearm_core::world::ObstacleShape;

    /// A canvas-backed drawing area of `size`, drawn by `f`.
    fn drawn(size: (u32, u32), f: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> Result<(), String>) -> Canvas {
        let mut buffer = vec![0u8; 3 * size.0 as usize * size.1 as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buffer, size).into_drawing_area();
            f(&root).unwrap();
            root.present().unwrap();
        }
        Canvas::from_rgb(size.0, size.1, buffer)
    }

    /// Verdicts are coloured green for a pass, red for a failure or anything unexpected, grey for an expected
    /// failure and a task the planner could not do.
    #[test]
    fn verdicts_have_their_colours() {
        assert_eq!(Verdict::of("pass", false), Verdict::Pass);
        for (v, unexpected) in [("UNEXPECTED FAILURE", true), ("UNEXPECTED PASS", true), ("interrupted", true)] {
            assert_eq!(Verdict::of(v, unexpected), Verdict::Fail, "{v}");
        }
        assert_eq!(Verdict::of("error: scenario x: cannot read", true), Verdict::Fail);
        assert_eq!(Verdict::of("expected failure", false), Verdict::Expected);
        assert_eq!(Verdict::of("error: cannot do: the target is 5.0000 m from the base", true), Verdict::Expected);
    }

    /// A contact sheet has a tile per run, row by row, each framed in its verdict's colour, its picture inside;
    /// a run without a log a grey tile.
    #[test]
    fn the_contact_sheet_has_a_tile_per_run_in_its_verdict_colour() {
        let mut scene = Scene::default();
        let ball = shape_entity(
            "b",
            &ObstacleShape::Sphere { radius: 0.1 },
            &Isometry3::identity(),
            color(1.0, 0.0, 0.0, 1.0),
            0,
        );
        scene.apply(1, &SceneUpdate { deletions: vec![], entities: vec![ball] });
        let picture = tile(&scene);
        assert_eq!((picture.width(), picture.height()), TILE);
        let runs = [
            ("a", "pass", false, true),
            ("b", "UNEXPECTED FAILURE", true, true),
            ("c", "expected failure", false, false),
            ("d", "pass", false, false),
            ("e", "error: cannot do: far", true, false),
        ];
        let tiles: Vec<SheetTile> = runs
            .iter()
            .map(|(name, verdict, unexpected, log)| SheetTile {
                name: name.to_string(),
                verdict: verdict.to_string(),
                colour: Verdict::of(verdict, *unexpected),
                picture: log.then(|| picture.clone()),
            })
            .collect();
        let (size, columns) = sheet_size(tiles.len());
        assert_eq!((size, columns), ((3 * SHEET_CELL.0, 2 * SHEET_CELL.1), 3));
        let c = drawn(size, |root| sheet(root, &tiles, columns));
        for (i, t) in tiles.iter().enumerate() {
            let (x, y) = ((i % columns) as u32 * SHEET_CELL.0, (i / columns) as u32 * SHEET_CELL.1);
            let RGBColor(r, g, b) = t.colour.colour();
            assert_eq!(c.pixel(x + 1, y + TILE.1 / 2), Some([r, g, b]), "tile {i}'s frame");
            assert_eq!(c.pixel(x + TILE.0 + 2 * FRAME - 1, y + 1), Some([r, g, b]), "tile {i}'s frame");
            assert_eq!(c.pixel(x + 1, y + TILE.1 + 2 * FRAME), Some([255, 255, 255]), "tile {i}'s frame ends");
            let centre = (x + FRAME + TILE.0 / 2, y + FRAME + TILE.1 / 2);
            let inside = c.pixel(centre.0 + 25, centre.1 - 30).unwrap();
            match t.picture {
                Some(_) => assert_eq!(Some(inside), picture.pixel(TILE.0 / 2 + 25, TILE.1 / 2 - 30), "tile {i}"),
                None => assert_eq!(inside, [225, 225, 225], "tile {i}: no log"),
            }
        }
        // The sixth place of the grid is empty.
        assert_eq!(c.pixel(2 * SHEET_CELL.0 + 1, SHEET_CELL.1 + TILE.1 / 2), Some([255, 255, 255]));
    }

    /// The three views of an empty scene, of one without a usable number and of one of no size still draw.
    #[test]
    fn three_views_of_degenerate_scenes_draw() {
        let caption = Caption { scenario: "s", phase: "", t: f64::NAN };
        let mut nan = Scene::default();
        let e = shape_entity(
            "n",
            &ObstacleShape::Sphere { radius: f64::NAN },
            &Isometry3::identity(),
            color(1.0, 0.0, 0.0, 1.0),
            0,
        );
        nan.apply(0, &SceneUpdate { deletions: vec![], entities: vec![e] });
        for scene in [Scene::default(), nan] {
            let c = drawn(THREE_VIEWS, |root| three_views(root, &scene, &caption));
            assert!(c.rgb().iter().any(|&v| v < 255), "the axes are drawn");
            let c = drawn(GIF_SIZE, |root| frame(root, &scene, &scene.bounds(), &caption));
            assert_eq!(c.rgb().len(), 3 * (GIF_SIZE.0 * GIF_SIZE.1) as usize);
        }
    }
}
