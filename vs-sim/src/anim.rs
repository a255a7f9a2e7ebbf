//! Pictures of what the camera sees during a run: an animation of the camera view
//! (`camera.png`, an animated PNG) and single frames at chosen times
//! (`camera_t<T>.png`), as `vs sim` writes them.
//!
//! # A frame
//!
//! The camera image, shrunk ([`FilmSettings::shrink`], 2 by default: 320 × 240 for a
//! 640 × 480 camera), with a strip of [`FilmSettings::strip`] pixels under it:
//!
//! - **the image**: with `[vision] pipeline = "image"`, the frame the tracker measured,
//!   rendered again from the shot's pose and render settings (its noise seed among
//!   them: the same bytes); with the analytic pipeline, the scene
//!   ([`Scenario::scene`]) rendered without noise or blur at the shot's pose.
//! - **the detections** (green, `vs_vision::draw`): with the image pipeline, the tracked
//!   primitives (a dot as a ring with a cross, a line or a direction as its tracked
//!   image line across the image), a lost parameter in red at its last tracked position
//!   and named in the strip. With the analytic pipeline (y from the model, nothing
//!   detected), the images the measured y is computed from (before its noise), as the
//!   model forms them at the shot's pose (`vs_vision::draw::model_marks`): a point's
//!   pixel, a line's image line, and a direction, whose (orthographic) image has no
//!   position, as a line of that image direction through the principal point, so that
//!   it stays in view when the scene's segment leaves it.
//! - **the desired features** (blue), when the scenario gives `desired.q`: the same
//!   marks seen from `desired.q` (image pipeline: the feature's primitives there, a dot's
//!   centre or a segment's image line, where the tracker would find them). A scenario
//!   that gives `desired.y` alone has no desired image: nothing is drawn in blue (y_d is
//!   in the strip's label for a one-row feature). A run converges to y_d, not to
//!   `desired.q`: for a feature of fewer rows than joints the final image may differ
//!   from the blue one (`paper_angle`: the same cosine between other lines).
//! - **the strip**: `max |Δy|` (the log's true image error, feature units) against time
//!   on a log scale, from t = 0 to the frame's time over the axis of the whole run (the
//!   largest and smallest decades at the left; a grey rule at the frame's time), and a
//!   label with the frame's time, its `max |Δy|` and, for a one-row feature, the
//!   measured y of the frame and y_d.
//!
//! # The animation
//!
//! At most [`FilmSettings::max_frames`] frames, one every
//! `max(1 / fps, duration / (max_frames − 1))` seconds of the run (the first camera
//! frame at or after each multiple), played at [`FilmSettings::fps`]: a run up to
//! `(max_frames − 1) / fps` (9.9 s by default) plays in real time, a longer one faster; a
//! run that stops early ends at its last frame. It loops. Encoded as an 8-bit palette
//! PNG (128 grey levels and the overlay's colours) whose frames after the first hold only
//! the pixels that changed (the others transparent): 40–180 kB for 100 frames of the
//! built-in scenarios (noise-free and σ = 4).
//! With sensor noise σ (image pipeline) a grey pixel is redrawn only when it changes by
//! more than 3 √2 σ / shrink grey levels (three standard deviations of the difference of
//! two frames' noise, shrunk), so the background's noise stays that of the first frame:
//! the animation is lossy there; the single frames are exact RGB PNGs.
//!
//! Recording: [`shot_interval`] for [`Simulation::record_shots`] (off unless asked, as
//! it allocates per shot), then [`CameraFilm::of_run`] after the run.

use std::path::{Path, PathBuf};

use nalgebra::SVector;
use plotters::prelude::*;
use vs_runtime::feature::FeatureInfo;
use vs_vision::draw::{detections, model_marks, Mark, Rgb, RgbImage, DESIRED, LOST, TRACKED};
use vs_vision::measure::ParamObservation;
use vs_vision::render::{render, Primitive, RenderSettings, View};

use crate::log::SimLog;
use crate::scenario::Scenario;
use crate::sim::{CameraShot, Simulation};

/// Most shots a run keeps ([`shot_interval`]): the frames at chosen times are at most
/// `duration / MAX_SHOTS` before the time asked.
pub const MAX_SHOTS: f64 = 20_000.0;

/// The colour of the error trace.
const TRACE: Rgb = [215, 100, 0];
/// The strip's background and frame.
const PAPER: Rgb = [255, 255, 255];
const RULE: Rgb = [200, 200, 200];

/// Size and timing of the pictures (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct FilmSettings {
    /// Camera pixels per picture pixel along each axis (≥ 1).
    pub shrink: usize,
    /// Playback rate of the animation (frames per second of playback).
    pub fps: f64,
    /// Most frames of the animation (≥ 2).
    pub max_frames: usize,
    /// Height of the error strip under the image (picture pixels, ≥ 40).
    pub strip: usize,
}

impl Default for FilmSettings {
    /// Half size, 10 fps, at most 100 frames, a 56-pixel strip.
    fn default() -> Self {
        FilmSettings {
            shrink: 2,
            fps: 10.0,
            max_frames: 100,
            strip: 56,
        }
    }
}

/// The interval (s) at which to record shots for pictures of a run of `duration`
/// seconds whose camera takes a frame every `camera_period` seconds: every frame, or
/// one every `duration / MAX_SHOTS` when that is more (bounded memory).
pub fn shot_interval(duration: f64, camera_period: f64) -> f64 {
    camera_period.max(duration / MAX_SHOTS)
}

/// The default times of the single frames (s): the start, a quarter, half and the end
/// of a run of `duration` seconds.
pub fn default_times(duration: f64) -> Vec<f64> {
    [0.0, 0.25, 0.5, 1.0].iter().map(|f| f * duration).collect()
}

/// The file name of the frame at time `t` (s): `camera_t<T>.png`, T in seconds with at
/// most 3 decimals (`camera_t0.png`, `camera_t2.5.png`).
pub fn frame_name(t: f64) -> String {
    let s = format!("{t:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    format!("camera_t{s}.png")
}

/// What was written by [`CameraFilm::write`].
#[derive(Clone, Debug, PartialEq)]
pub struct Written {
    /// The files, animation first.
    pub files: Vec<PathBuf>,
    /// Frames of the animation.
    pub frames: usize,
    /// Size of the animation (bytes).
    pub bytes: u64,
}

/// The camera's shots of a finished run with what is needed to draw them (module docs).
#[derive(Clone, Debug)]
pub struct CameraFilm {
    shots: Vec<CameraShot>,
    /// The camera's view at each shot.
    views: Vec<View>,
    /// Everything rendered; the feature's primitives first, one per parameter.
    scene: Vec<Primitive>,
    params: Vec<String>,
    /// The feature and its true geometry (the analytic pipeline's marks).
    info: FeatureInfo,
    lambda: Vec<f64>,
    /// Rendering of the analytic pipeline's frames (no noise, no blur).
    analytic: RenderSettings,
    desired: Vec<Mark>,
    y_d: Vec<f64>,
    duration: f64,
}

impl CameraFilm {
    /// The shots `sim` recorded ([`Simulation::record_shots`]) during its run of `scn`,
    /// with the scene (the image pipeline's, or [`Scenario::scene`]) and the desired
    /// image (`desired.q`).
    ///
    /// # Errors
    /// No shot was recorded; the scene does not build (the scenario's error).
    pub fn of_run<const N: usize>(scn: &Scenario, sim: &Simulation<N>) -> Result<Self, String> {
        let shots = sim.shots().to_vec();
        if shots.is_empty() {
            return Err(format!(
                "{}: no camera shot was recorded (Simulation::record_shots before the run)",
                scn.path.display()
            ));
        }
        let built = scn.scene(sim).map_err(|e| e.to_string())?;
        let (scene, analytic) = match sim.vision() {
            Some(v) => (v.scene.clone(), v.settings.clone()),
            None => (
                built.primitives(),
                built.settings(&RenderSettings::default()),
            ),
        };
        let analytic = RenderSettings {
            noise_sigma: 0.0,
            blur_sigma: 0.0,
            ..analytic
        };
        let info = sim.feature().info();
        let n = info.params.len();
        let desired = match &scn.file.desired.q {
            Some(q) if q.len() == N => {
                let view = sim.camera_view(&SVector::<f64, N>::from_column_slice(q));
                match sim.vision() {
                    // where the tracker would see the primitives
                    Some(_) => scene[..n]
                        .iter()
                        .filter_map(|p| Mark::of_primitive(&view, p))
                        .collect(),
                    None => model_marks(info, sim.lambda(), &scene[..n], &view),
                }
            }
            _ => Vec::new(),
        };
        let views = shots
            .iter()
            .map(|s| sim.camera_view(&SVector::<f64, N>::from_column_slice(&s.q)))
            .collect();
        let cfg = sim.config();
        Ok(CameraFilm {
            shots,
            views,
            scene,
            params: info.params.iter().map(|p| p.name.clone()).collect(),
            info: info.clone(),
            lambda: sim.lambda().to_vec(),
            analytic,
            desired,
            y_d: sim.controller().desired().to_vec(),
            duration: cfg.steps as f64 * cfg.dt,
        })
    }

    /// The shots.
    pub fn shots(&self) -> &[CameraShot] {
        &self.shots
    }

    /// The indices of the shots of the animation (module docs).
    pub fn animation_shots(&self, settings: &FilmSettings) -> Vec<usize> {
        let every =
            (1.0 / settings.fps).max(self.duration / (settings.max_frames.max(2) - 1) as f64);
        let mut out: Vec<usize> = Vec::new();
        let mut i = 0;
        for k in 0..settings.max_frames.max(2) {
            let t = k as f64 * every;
            if t > self.duration + 1e-9 {
                break;
            }
            while i < self.shots.len() && self.shots[i].t + 1e-9 < t {
                i += 1;
            }
            if i == self.shots.len() {
                break;
            }
            if out.last() != Some(&i) {
                out.push(i);
            }
        }
        // a run that stopped early ends on its last shot
        let last = self.shots.len() - 1;
        if out.last() != Some(&last) && out.len() < settings.max_frames {
            out.push(last);
        }
        out
    }

    /// The index of the shot shown at time `t` (s): the last one not after it (the first
    /// shot for an earlier time).
    pub fn shot_at(&self, t: f64) -> usize {
        self.shots
            .iter()
            .rposition(|s| s.t <= t + 1e-9)
            .unwrap_or(0)
    }

    /// Each parameter's last tracked observation up to shot `i` (image pipeline).
    fn last_tracked(&self, i: usize) -> Vec<Option<ParamObservation>> {
        let mut last = vec![None; self.params.len()];
        for s in self.shots[..=i].iter().rev() {
            if let Some(obs) = &s.observations {
                for (l, o) in last.iter_mut().zip(obs) {
                    if l.is_none() && o.image.is_some() {
                        *l = Some(*o);
                    }
                }
            }
            if last.iter().all(Option::is_some) {
                break;
            }
        }
        last
    }

    /// The composed frame of shot `i` (module docs) with the error trace of `log`.
    pub fn frame(&self, i: usize, log: &SimLog, settings: &FilmSettings) -> RgbImage {
        self.compose(i, &Trace::of_log(log), settings)
    }

    fn compose(&self, i: usize, trace: &Trace, settings: &FilmSettings) -> RgbImage {
        let (shot, view) = (&self.shots[i], &self.views[i]);
        let img = render(
            view,
            &self.scene,
            shot.render.as_ref().unwrap_or(&self.analytic),
        );
        let mut pic = RgbImage::from_gray(&img, settings.shrink);
        let n = self.params.len();
        let (marks, lost): (Vec<(Mark, Rgb)>, Vec<&str>) = match &shot.observations {
            Some(obs) => (
                detections(obs, &self.last_tracked(i)),
                obs.iter()
                    .zip(&self.params)
                    .filter(|(o, _)| o.image.is_none())
                    .map(|(_, p)| p.as_str())
                    .collect(),
            ),
            None => (
                model_marks(&self.info, &self.lambda, &self.scene[..n], view)
                    .into_iter()
                    .map(|m| (m, TRACKED))
                    .collect(),
                Vec::new(),
            ),
        };
        pic.overlay(&marks, &self.desired);
        // the strip under the image
        let h = pic.height;
        pic.data
            .extend(std::iter::repeat_n(PAPER, pic.width * settings.strip).flatten());
        pic.height += settings.strip;
        let mut label = format!("t = {:.2} s   max|Δy| = {:.2e}", shot.t, trace.at(shot.t));
        if let (Some(y), [yd]) = (&shot.y, self.y_d.as_slice()) {
            label += &format!("   y = {:.4}  y_d = {yd:.4}", y[0]);
        }
        trace.draw(&mut pic, h, shot.t, self.duration, &label, &lost);
        pic
    }

    /// Writes the animation `dir/camera.png` and the frames at `times` (s, each within
    /// the run; the shot of [`CameraFilm::shot_at`]) as `dir/`[`frame_name`]; `dir`
    /// must exist.
    ///
    /// # Errors
    /// I/O and encoding errors, naming the file.
    pub fn write(
        &self,
        dir: &Path,
        log: &SimLog,
        times: &[f64],
        settings: &FilmSettings,
    ) -> Result<Written, String> {
        let trace = Trace::of_log(log);
        let path = dir.join("camera.png");
        let idx = self.animation_shots(settings);
        // the shrunk image's noise σ / shrink: a grey change within 3 σ of the
        // difference of two frames' noise is not redrawn
        let sigma = self.shots[0].render.as_ref().map_or(0.0, |r| r.noise_sigma);
        let tolerance =
            (3.0 * std::f64::consts::SQRT_2 * sigma / settings.shrink.max(1) as f64).ceil() as u8;
        let err = |e: String| format!("{}: {e}", path.display());
        let first = self.compose(idx[0], &trace, settings);
        let mut apng = Apng::create(
            &path,
            first.width,
            first.height,
            idx.len(),
            settings.fps,
            tolerance,
        )
        .map_err(err)?;
        apng.frame(&first).map_err(err)?;
        for &i in &idx[1..] {
            apng.frame(&self.compose(i, &trace, settings))
                .map_err(err)?;
        }
        apng.finish().map_err(err)?;
        let bytes = std::fs::metadata(&path)
            .map_err(|e| err(e.to_string()))?
            .len();
        let mut files = vec![path];
        for &t in times {
            let p = dir.join(frame_name(t));
            let pic = self.compose(self.shot_at(t), &trace, settings);
            crate::plot::write_png_sized(&p, pic.width as u32, pic.height as u32, true, &pic.data)?;
            files.push(p);
        }
        Ok(Written {
            files,
            frames: idx.len(),
            bytes,
        })
    }
}

/// `log10 max |Δy|` of a run's log against time, for the strip.
struct Trace {
    /// `(t, log10 max |Δy|)`, about two points a picture pixel.
    points: Vec<(f64, f64)>,
    /// The decades shown: `lo ..= hi` (integers).
    lo: f64,
    hi: f64,
}

impl Trace {
    fn of_log(log: &SimLog) -> Self {
        let n = log.len();
        let stride = n.div_ceil(1000).max(1);
        let raw: Vec<(f64, f64)> = (0..n)
            .filter(|i| i % stride == 0 || i + 1 == n)
            .map(|i| (log.t(i), log.max_abs_dy(i)))
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        let top = raw.iter().map(|p| p.1).fold(0.0_f64, f64::max);
        let floor = if top > 0.0 { top * 1e-12 } else { 1e-12 };
        let points: Vec<(f64, f64)> = raw
            .iter()
            .map(|&(t, e)| (t, e.max(floor).log10()))
            .collect();
        let hi = points.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        let lo = points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let (lo, hi) = if hi.is_finite() {
            (lo.floor(), hi.ceil().max(lo.floor() + 1.0))
        } else {
            (-1.0, 0.0)
        };
        Trace { points, lo, hi }
    }

    /// `max |Δy|` at the last point not after `t`.
    fn at(&self, t: f64) -> f64 {
        self.points
            .iter()
            .take_while(|p| p.0 <= t + 1e-9)
            .last()
            .map_or(f64::NAN, |p| 10f64.powf(p.1))
    }

    /// Draws the strip from picture row `top`: the label, the axis and the trace up to
    /// `t` over `0 ..= duration`, the lost parameters' names.
    fn draw(
        &self,
        pic: &mut RgbImage,
        top: usize,
        t: f64,
        duration: f64,
        label: &str,
        lost: &[&str],
    ) {
        let (w, strip) = (pic.width as f64, (pic.height - top) as f64);
        let (x0, x1) = (30.0, w - 6.0);
        let (y0, y1) = (top as f64 + 19.0, top as f64 + strip - 5.0);
        let px = |s: f64| x0 + (x1 - x0) * (s / duration.max(1e-12)).clamp(0.0, 1.0);
        let py = |v: f64| y1 - (y1 - y0) * ((v - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0);
        // the frame of the plot and the present time
        for (a, b) in [
            ([x0, y0], [x1, y0]),
            ([x0, y1], [x1, y1]),
            ([x0, y0], [x0, y1]),
            ([x1, y0], [x1, y1]),
        ] {
            pic.picture_segment(a, b, RULE);
        }
        pic.picture_segment([px(t), y0], [px(t), y1], RULE);
        let mut prev: Option<[f64; 2]> = None;
        for &(s, v) in self.points.iter().take_while(|p| p.0 <= t + 1e-9) {
            let p = [px(s), py(v)];
            if let Some(q) = prev {
                pic.picture_segment(q, p, TRACE);
            }
            prev = Some(p);
        }
        // text (plotters, the plots' embedded font)
        crate::plot::register_font();
        let (width, height) = (pic.width as u32, pic.height as u32);
        let root = BitMapBackend::with_buffer(&mut pic.data, (width, height)).into_drawing_area();
        let text = |s: &str, x: f64, y: f64, size: u32, c: Rgb| {
            let style = ("sans-serif", size)
                .into_font()
                .color(&RGBColor(c[0], c[1], c[2]));
            // drawing text into a buffer of the right size cannot fail
            let _ = root.draw(&Text::new(s.to_string(), (x as i32, y as i32), style));
        };
        text(label, 4.0, top as f64 + 3.0, 12, [0, 0, 0]);
        // (+ 0.0: no "1e-0")
        text(
            &format!("1e{}", self.hi + 0.0),
            2.0,
            y0 - 1.0,
            9,
            [90, 90, 90],
        );
        text(
            &format!("1e{}", self.lo + 0.0),
            2.0,
            y1 - 9.0,
            9,
            [90, 90, 90],
        );
        if !lost.is_empty() {
            text(
                &format!("lost: {}", lost.join(", ")),
                x1 - 90.0,
                y0 + 2.0,
                11,
                LOST,
            );
        }
        let _ = root.present();
    }
}

/// An animation read back from a file written by [`CameraFilm::write`] (to check it).
#[derive(Clone, Debug, PartialEq)]
pub struct Decoded {
    /// Width (pixels).
    pub width: usize,
    /// Height (pixels).
    pub height: usize,
    /// The number of frames its `acTL` chunk declares.
    pub declared: u32,
    /// The number of `fcTL` chunks (frame controls) in the file.
    pub frame_controls: usize,
    /// Frame delay (s).
    pub delay: f64,
    /// Each frame as shown, composed over the previous ones: RGB, row-major.
    pub frames: Vec<Vec<u8>>,
}

/// Reads an animation written by [`CameraFilm::write`]: 8-bit palette frames blended
/// over the previous ones, index 0 transparent.
///
/// # Errors
/// I/O and decoding errors; a file that is not such an animation.
pub fn read_animation(path: &Path) -> Result<Decoded, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    // count the frame controls in the chunk sequence, independently of the decoder
    let (mut at, mut frame_controls) = (8, 0);
    while at + 8 <= bytes.len() {
        let len = u32::from_be_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
        frame_controls += usize::from(&bytes[at + 4..at + 8] == b"fcTL");
        at += 12 + len as usize;
    }
    let mut r = png::Decoder::new(bytes.as_slice())
        .read_info()
        .map_err(|e| err(&e))?;
    let info = r.info();
    let (width, height) = (info.width as usize, info.height as usize);
    let declared = info
        .animation_control
        .ok_or_else(|| err(&"not animated (no acTL chunk)"))?
        .num_frames;
    let delay = info.frame_control.map_or(0.0, |f| {
        f64::from(f.delay_num) / f64::from(if f.delay_den == 0 { 100 } else { f.delay_den })
    });
    let palette = info
        .palette
        .as_ref()
        .ok_or_else(|| err(&"no palette"))?
        .to_vec();
    let mut buf = vec![0u8; r.output_buffer_size()];
    let mut shown = vec![0u8; width * height];
    let mut frames = Vec::new();
    for k in 0..declared {
        r.next_frame(&mut buf).map_err(|e| err(&e))?;
        let fc = r
            .info()
            .frame_control
            .ok_or_else(|| err(&"a frame without fcTL"))?;
        let (x0, y0) = (fc.x_offset as usize, fc.y_offset as usize);
        let (fw, fh) = (fc.width as usize, fc.height as usize);
        for j in 0..fh {
            for i in 0..fw {
                let v = buf[j * fw + i];
                if k == 0 || v != 0 {
                    shown[(y0 + j) * width + x0 + i] = v;
                }
            }
        }
        frames.push(
            shown
                .iter()
                .flat_map(|&v| {
                    let o = 3 * v as usize;
                    [palette[o], palette[o + 1], palette[o + 2]]
                })
                .collect(),
        );
    }
    Ok(Decoded {
        width,
        height,
        declared,
        frame_controls,
        delay,
        frames,
    })
}

/// An animated palette PNG written frame by frame (module docs).
struct Apng {
    writer: png::Writer<std::io::BufWriter<std::fs::File>>,
    palette: Palette,
    /// The palette indices on screen after the last frame.
    shown: Vec<u8>,
    width: usize,
    tolerance: u8,
}

impl Apng {
    fn create(
        path: &Path,
        width: usize,
        height: usize,
        frames: usize,
        fps: f64,
        tolerance: u8,
    ) -> Result<Self, String> {
        let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
        let palette = Palette::new();
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
        enc.set_color(png::ColorType::Indexed);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_palette(palette.rgb());
        enc.set_trns(vec![0u8]);
        enc.set_compression(png::Compression::Best);
        let e = |e: png::EncodingError| e.to_string();
        enc.set_animated(frames as u32, 0).map_err(e)?;
        let ms = (1000.0 / fps).round().clamp(1.0, 65535.0) as u16;
        enc.set_frame_delay(ms, 1000).map_err(e)?;
        let writer = enc.write_header().map_err(e)?;
        Ok(Apng {
            writer,
            palette,
            shown: Vec::new(),
            width,
            tolerance,
        })
    }

    /// Adds a frame: the first in full, the next ones as the box of changed pixels with
    /// the unchanged ones transparent, blended over what is shown.
    fn frame(&mut self, pic: &RgbImage) -> Result<(), String> {
        let e = |e: png::EncodingError| e.to_string();
        // `while` loops: in the dev profile a `Range`'s `next` is a call, which cost half
        // of this function's time
        let d = &pic.data;
        let n = d.len() / 3;
        let mut idx = vec![0u8; n];
        let mut k = 0;
        while k < n {
            idx[k] = self.palette.index([d[3 * k], d[3 * k + 1], d[3 * k + 2]]);
            k += 1;
        }
        if self.shown.is_empty() {
            self.writer.write_image_data(&idx).map_err(e)?;
            self.shown = idx;
            return Ok(());
        }
        let w = self.width;
        let mut changed = vec![false; n];
        let (mut i0, mut i1, mut j0, mut j1) = (w, 0, usize::MAX, 0);
        k = 0;
        while k < n {
            if !self.palette.same(idx[k], self.shown[k], self.tolerance) {
                changed[k] = true;
                let (i, j) = (k % w, k / w);
                (i0, i1) = (i0.min(i), i1.max(i));
                (j0, j1) = (j0.min(j), j1.max(j));
            }
            k += 1;
        }
        if j0 == usize::MAX {
            // nothing changed: one transparent pixel
            (i0, i1, j0, j1) = (0, 0, 0, 0);
        }
        let (fw, fh) = (i1 - i0 + 1, j1 - j0 + 1);
        let mut sub = vec![0u8; fw * fh];
        for j in j0..=j1 {
            let (mut i, mut k, mut o) = (i0, j * w + i0, (j - j0) * fw);
            while i <= i1 {
                if changed[k] {
                    sub[o] = idx[k];
                    self.shown[k] = idx[k];
                }
                (i, k, o) = (i + 1, k + 1, o + 1);
            }
        }
        self.writer.reset_frame_position().map_err(e)?;
        self.writer
            .set_frame_dimension(fw as u32, fh as u32)
            .map_err(e)?;
        self.writer
            .set_frame_position(i0 as u32, j0 as u32)
            .map_err(e)?;
        self.writer.set_blend_op(png::BlendOp::Over).map_err(e)?;
        self.writer.write_image_data(&sub).map_err(e)
    }

    fn finish(self) -> Result<(), String> {
        self.writer.finish().map_err(|e| e.to_string())
    }
}

/// The animation's palette: index 0 transparent, 1–128 grey levels, then the overlay's
/// colours and tints of the red text on white.
struct Palette {
    colors: Vec<Rgb>,
    cache: std::collections::HashMap<Rgb, u8>,
}

/// Grey levels of the palette.
const GREYS: usize = 128;

impl Palette {
    fn new() -> Self {
        let mut colors: Vec<Rgb> = vec![[0, 0, 0]];
        colors.extend((0..GREYS).map(|k| {
            let g = (k as f64 * 255.0 / (GREYS - 1) as f64).round() as u8;
            [g, g, g]
        }));
        for c in [TRACKED, LOST, DESIRED, TRACE] {
            colors.push(c);
        }
        for f in [0.25, 0.5, 0.75] {
            colors.push(LOST.map(|v| (v as f64 + f * (255.0 - v as f64)).round() as u8));
        }
        Palette {
            colors,
            cache: Default::default(),
        }
    }

    fn rgb(&self) -> Vec<u8> {
        self.colors.iter().flatten().copied().collect()
    }

    fn grey_index(g: u8) -> u8 {
        1 + (g as f64 * (GREYS - 1) as f64 / 255.0).round() as u8
    }

    fn index(&mut self, c: Rgb) -> u8 {
        if c[0] == c[1] && c[1] == c[2] {
            return Self::grey_index(c[0]);
        }
        // the overlay's colours, then the cache of the others (anti-aliased text)
        if let Some(k) = self.colors[1 + GREYS..].iter().position(|p| *p == c) {
            return (1 + GREYS + k) as u8;
        }
        if let Some(&k) = self.cache.get(&c) {
            return k;
        }
        let d = |p: &Rgb| -> i32 { (0..3).map(|i| (p[i] as i32 - c[i] as i32).pow(2)).sum() };
        let k = (1..self.colors.len())
            .min_by_key(|&k| d(&self.colors[k]))
            .unwrap_or(1) as u8;
        self.cache.insert(c, k);
        k
    }

    /// Whether index `a` may stay on screen for `b`: equal, or two greys within
    /// `tolerance` levels.
    fn same(&self, a: u8, b: u8, tolerance: u8) -> bool {
        let grey = |k: u8| (1..=GREYS as u8).contains(&k);
        a == b
            || (tolerance > 0
                && grey(a)
                && grey(b)
                && self.colors[a as usize][0].abs_diff(self.colors[b as usize][0]) <= tolerance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `scenarios/NAME.toml` with `extra` appended and the duration set, run with shots
    /// recorded; the film and the log.
    fn filmed(name: &str, extra: &str, duration: f64) -> (CameraFilm, SimLog) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios")
            .join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&path).unwrap() + extra;
        let mut scn = Scenario::from_str(&text, path).unwrap();
        scn.file.timing.duration = duration;
        let feature = vs_generated::model(scn.file.feature.name.as_deref().unwrap()).unwrap();
        let mut sim = scn.build::<3>(feature).unwrap();
        sim.record_shots(shot_interval(duration, 1.0 / scn.file.camera.rate));
        sim.run(&scn.name, |_, _| {});
        let film = CameraFilm::of_run(&scn, &sim).unwrap();
        (film, sim.into_log())
    }

    fn tmp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("vs-sim-anim-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// The mean position of the picture pixels of colour `c` in the camera part.
    fn centroid(rgb: &[u8], width: usize, rows: usize, c: Rgb) -> Option<[f64; 2]> {
        let (mut n, mut su, mut sv) = (0.0, 0.0, 0.0);
        for (k, p) in rgb.chunks_exact(3).take(width * rows).enumerate() {
            if p == c {
                (n, su, sv) = (n + 1.0, su + (k % width) as f64, sv + (k / width) as f64);
            }
        }
        (n > 0.0).then(|| [su / n, sv / n])
    }

    #[test]
    fn an_analytic_run_writes_an_animation_whose_frames_follow_the_point() {
        let (film, log) = filmed("point_arm3", "", 2.0);
        let dir = tmp("analytic");
        let s = FilmSettings::default();
        let w = film.write(&dir, &log, &[0.0, 0.5, 2.0], &s).unwrap();
        // one frame every 0.1 s of the 2 s run, t = 0 and t = 2 included
        assert_eq!(w.frames, 21);
        let names: Vec<String> = w
            .files
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "camera.png",
                "camera_t0.png",
                "camera_t0.5.png",
                "camera_t2.png"
            ]
        );
        let a = read_animation(&dir.join("camera.png")).unwrap();
        assert_eq!((a.width, a.height), (320, 240 + 56));
        assert_eq!((a.declared, a.frame_controls, a.frames.len()), (21, 21, 21));
        assert!((a.delay - 0.1).abs() < 1e-9, "{}", a.delay);
        assert_eq!(
            w.bytes,
            std::fs::metadata(dir.join("camera.png")).unwrap().len()
        );
        assert!(w.bytes < 100_000, "{} bytes", w.bytes);
        // the point's mark moves towards the desired one (blue) as the run converges
        let (first, last) = (&a.frames[0], &a.frames[20]);
        let g0 = centroid(first, 320, 240, TRACKED).unwrap();
        let g1 = centroid(last, 320, 240, TRACKED).unwrap();
        let goal = centroid(last, 320, 240, DESIRED).unwrap();
        let d = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        assert!(d(g0, g1) > 5.0, "{g0:?} → {g1:?}");
        assert!(
            d(g1, goal) < 0.5 * d(g0, goal),
            "{g0:?} → {g1:?}, goal {goal:?}"
        );
        // the frames as shown are the composed ones (in the palette's colours)
        let mut pal = Palette::new();
        let idx = film.animation_shots(&s);
        for k in [1, 20] {
            let pic = film.frame(idx[k], &log, &s);
            let shown: Vec<u8> = pic
                .data
                .chunks_exact(3)
                .flat_map(|c| {
                    let k = pal.index([c[0], c[1], c[2]]);
                    pal.colors[k as usize]
                })
                .collect();
            assert!(shown == a.frames[k], "frame {k} is not shown as composed");
        }
        // every frame differs from the one before while the point moves
        for k in 1..5 {
            assert_ne!(a.frames[k - 1], a.frames[k], "frame {k}");
        }
        // the frames at chosen times: the composed size, the frame at 0 is the first
        for f in &names[1..] {
            let d = png::Decoder::new(std::fs::File::open(dir.join(f)).unwrap());
            let r = d.read_info().unwrap();
            assert_eq!((r.info().width, r.info().height), (320, 296), "{f}");
        }
        let still = film.frame(film.shot_at(0.0), &log, &s);
        assert_eq!(centroid(&still.data, 320, 240, TRACKED), Some(g0));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_image_run_shows_the_tracker_detections_on_the_rendered_frames() {
        let extra = "\n[vision]\npipeline = \"image\"\nnoise = 4.0\n";
        let (film, log) = filmed("point_arm3", extra, 1.0);
        let shot = &film.shots()[film.shot_at(0.5)];
        let obs = shot.observations.as_ref().unwrap();
        let g = obs[0].image.unwrap();
        // the detection is drawn at the tracked dot (picture pixels: half the camera's)
        let pic = film.frame(film.shot_at(0.5), &log, &FilmSettings::default());
        let c = centroid(&pic.data, 320, 240, TRACKED).unwrap();
        let want = pic.to_picture([g[0] / g[2], g[1] / g[2]]);
        assert!(
            (c[0] - want[0]).hypot(c[1] - want[1]) < 1.0,
            "{c:?} {want:?}"
        );
        let dir = tmp("image");
        let w = film
            .write(&dir, &log, &[1.0], &FilmSettings::default())
            .unwrap();
        assert_eq!(w.frames, 11);
        let a = read_animation(&dir.join("camera.png")).unwrap();
        assert_eq!((a.frame_controls, a.frames.len()), (11, 11));
        assert_ne!(a.frames[0], a.frames[10]);
        assert!(dir.join("camera_t1.png").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_long_run_is_capped_at_max_frames() {
        let (film, _) = filmed("point_arm3", "", 20.0);
        let s = FilmSettings::default();
        let idx = film.animation_shots(&s);
        assert_eq!(idx.len(), 100);
        assert_eq!(film.shots()[idx[0]].t, 0.0);
        assert!((film.shots()[idx[99]].t - 20.0).abs() < 1e-9);
        // the shots: every camera frame (100 fps)
        assert_eq!(film.shots().len(), 2001);
        assert!((film.shots()[film.shot_at(7.355)].t - 7.35).abs() < 1e-9);
    }

    #[test]
    fn frame_names_and_default_times() {
        assert_eq!(frame_name(0.0), "camera_t0.png");
        assert_eq!(frame_name(2.5), "camera_t2.5.png");
        assert_eq!(frame_name(10.0), "camera_t10.png");
        assert_eq!(frame_name(0.1234), "camera_t0.123.png");
        assert_eq!(default_times(8.0), [0.0, 2.0, 4.0, 8.0]);
        assert_eq!(shot_interval(10.0, 0.01), 0.01);
        assert_eq!(shot_interval(1000.0, 0.01), 0.05);
    }
}
