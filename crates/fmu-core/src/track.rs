//! A closed circuit as a chain of segments whose curvature is linear in distance.
//!
//! Both input formats end here: the project's JSON segment list and the TUMFTM
//! racetrack-database CSV of centre-line points (whose curvature is derived and
//! smoothed, then stored as linear-curvature segments between the points).

use serde::{Deserialize, Serialize};

use crate::Error;

/// The circuit every command uses unless told otherwise.
pub const DEFAULT_TRACK_JSON: &str = include_str!("../../../assets/handling-circuit.json");
/// A second, synthetic circuit: the virtual test bench's validation load cycle.
pub const TEST_TRACK_JSON: &str = include_str!("../../../assets/test-track.json");

/// One piece of track: length and curvature at start and end (1/m, positive = left turn).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    #[serde(rename = "L")]
    pub length: f64,
    pub k0: f64,
    pub k1: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    pub name: String,
    segments: Vec<Segment>,
    /// Distance at which each segment starts; one more entry holding the lap length.
    starts: Vec<f64>,
}

#[derive(Deserialize)]
struct TrackFile {
    name: String,
    segments: Vec<Segment>,
}

/// The length a TUMFTM centre line is smoothed over \[m\]: its points are a few metres
/// apart and noisy in curvature.
pub const TUMFTM_SMOOTHING_M: f64 = 15.0;

/// The longest lap a track may have \[m\]: the Nordschleife and more (the speed profile
/// holds a point every `profile.grid_m`).
pub const MAX_LAP_LENGTH_M: f64 = 100_000.0;
/// The sharpest curvature a segment may have \[1/m\].
pub const MAX_CURVATURE: f64 = 10.0;

impl Track {
    pub fn from_segments(name: impl Into<String>, segments: Vec<Segment>) -> Result<Self, Error> {
        if segments.is_empty() {
            return Err(Error::InvalidTrack("a track needs at least one segment".into()));
        }
        let mut starts = Vec::with_capacity(segments.len() + 1);
        let mut s = 0.0;
        for (i, seg) in segments.iter().enumerate() {
            if !(seg.length.is_finite() && seg.length > 0.0 && seg.k0.is_finite() && seg.k1.is_finite()) {
                return Err(Error::InvalidTrack(format!("segment {i}: length must be positive and curvatures finite")));
            }
            if seg.k0.abs() > MAX_CURVATURE || seg.k1.abs() > MAX_CURVATURE {
                return Err(Error::InvalidTrack(format!(
                    "segment {i}: a curvature above {MAX_CURVATURE} 1/m (a radius below 10 cm) is no road"
                )));
            }
            starts.push(s);
            s += seg.length;
        }
        if s > MAX_LAP_LENGTH_M {
            return Err(Error::InvalidTrack(format!(
                "a lap of {s} m is longer than {MAX_LAP_LENGTH_M} m (the speed profile holds a point every grid step)"
            )));
        }
        starts.push(s);
        Ok(Self { name: name.into(), segments, starts })
    }

    /// A track from the text of a file named `file_name`: a TUMFTM racetrack-database CSV
    /// (`.csv`, named after the file, its centre line smoothed over 15 m) or the project's
    /// JSON segments. The one place that decides, for the CLI, the FMU and Python alike; the
    /// caller reads the file (no I/O here).
    pub fn from_file_text(file_name: &str, text: &str) -> Result<Self, Error> {
        let path = std::path::Path::new(file_name);
        if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
            let stem = path.file_stem().map_or("track".into(), |s| s.to_string_lossy().into_owned());
            Self::from_tumftm_csv(stem, text, TUMFTM_SMOOTHING_M)
        } else {
            Self::from_json(text)
        }
    }

    /// The embedded default circuit.
    pub fn default_circuit() -> Self {
        Self::from_json(DEFAULT_TRACK_JSON).expect("the embedded track is valid")
    }

    /// The synthetic validation circuit.
    pub fn test_track() -> Self {
        Self::from_json(TEST_TRACK_JSON).expect("the embedded track is valid")
    }

    /// The project's segment format: `{"name": .., "segments": \[{"L":..,"k0":..,"k1":..}\]}`.
    pub fn from_json(text: &str) -> Result<Self, Error> {
        let file: TrackFile = serde_json::from_str(text).map_err(|e| Error::InvalidTrack(e.to_string()))?;
        Self::from_segments(file.name, file.segments)
    }

    /// TUMFTM racetrack-database CSV: `# x_m,y_m\[,w_tr_right_m,w_tr_left_m\]`, a closed loop
    /// without a repeated first point. Curvature comes from the points' headings, smoothed
    /// with a periodic moving average over about `smoothing_m` metres.
    pub fn from_tumftm_csv(name: impl Into<String>, text: &str, smoothing_m: f64) -> Result<Self, Error> {
        let mut points = Vec::new();
        for (line_no, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let mut fields = line.split(',').map(str::trim);
            let mut coordinate = |what: &str| -> Result<f64, Error> {
                fields
                    .next()
                    .and_then(|f| f.parse::<f64>().ok())
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| Error::InvalidTrack(format!("line {}: {what} is not a number", line_no + 1)))
            };
            let x = coordinate("x_m")?;
            let y = coordinate("y_m")?;
            points.push((x, y));
        }
        if points.len() < 4 {
            return Err(Error::InvalidTrack("a TUMFTM track needs at least four points".into()));
        }
        let n = points.len();
        let next = |i: usize| (i + 1) % n;
        let lengths: Vec<f64> = (0..n)
            .map(|i| {
                let (a, b) = (points[i], points[next(i)]);
                (b.0 - a.0).hypot(b.1 - a.1)
            })
            .collect();
        if let Some(i) = lengths.iter().position(|&l| l <= 1e-9) {
            return Err(Error::InvalidTrack(format!("points {i} and {} coincide", next(i))));
        }
        let heading: Vec<f64> = (0..n)
            .map(|i| {
                let (a, b) = (points[i], points[next(i)]);
                (b.1 - a.1).atan2(b.0 - a.0)
            })
            .collect();
        // Curvature at point i: heading change across it over the mean of the two chords.
        let raw: Vec<f64> = (0..n)
            .map(|i| {
                let prev = (i + n - 1) % n;
                let mut turn = heading[i] - heading[prev];
                turn = (turn + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
                turn / (0.5 * (lengths[i] + lengths[prev]))
            })
            .collect();
        let mean_spacing = lengths.iter().sum::<f64>() / n as f64;
        let half = ((smoothing_m / mean_spacing / 2.0).round() as usize).min((n - 1) / 2);
        // A running sum over the periodic window: linear in n whatever the window (summing
        // each window anew took 213 s for 3x10^5 points on a small circle).
        let width = 2 * half + 1;
        let mut sum: f64 = (0..width).map(|k| raw[(n + k - half) % n]).sum();
        let mut smooth = Vec::with_capacity(n);
        for i in 0..n {
            smooth.push(sum / width as f64);
            sum += raw[(i + half + 1) % n] - raw[(i + n - half) % n];
        }
        let segments = (0..n).map(|i| Segment { length: lengths[i], k0: smooth[i], k1: smooth[next(i)] }).collect();
        Self::from_segments(name, segments)
    }

    pub fn length(&self) -> f64 {
        *self.starts.last().unwrap()
    }

    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Curvature \[1/m\] at distance `s` (wrapped onto the lap).
    pub fn curvature(&self, s: f64) -> f64 {
        let s = s.rem_euclid(self.length());
        let i = match self.starts.binary_search_by(|start| start.total_cmp(&s)) {
            Ok(i) => i.min(self.segments.len() - 1),
            Err(i) => i - 1,
        };
        let seg = &self.segments[i];
        let u = ((s - self.starts[i]) / seg.length).clamp(0.0, 1.0);
        seg.k0 + (seg.k1 - seg.k0) * u
    }

    /// Centre line by integrating the heading (for plotting and checking closure).
    pub fn centre_line(&self, step_m: f64) -> Vec<(f64, f64)> {
        let n = (self.length() / step_m).ceil() as usize;
        let ds = self.length() / n as f64;
        let (mut x, mut y, mut heading) = (0.0, 0.0, 0.0);
        let mut out = Vec::with_capacity(n + 1);
        out.push((x, y));
        for i in 0..n {
            let k = self.curvature((i as f64 + 0.5) * ds);
            let mid = heading + 0.5 * k * ds;
            x += ds * mid.cos();
            y += ds * mid.sin();
            heading += k * ds;
            out.push((x, y));
        }
        out
    }
}

#[cfg(test)]
mod tests {

    /// A dense centre line (3x10^5 points on a 50 m circle, where the smoothing window spans
    /// most of the lap) is read in linear time and keeps its curvature.
    #[test]
    fn a_dense_centre_line_is_smoothed_in_linear_time() {
        let n = 300_000;
        let mut text = String::from("# x_m,y_m\n");
        for i in 0..n {
            let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            text += &format!("{},{}\n", 50.0 * a.cos(), 50.0 * a.sin());
        }
        let track = Track::from_tumftm_csv("dense", &text, 15.0).unwrap();
        assert!((track.length() - 2.0 * std::f64::consts::PI * 50.0).abs() < 1e-3);
        assert!((track.curvature(100.0) - 1.0 / 50.0).abs() < 1e-6, "{}", track.curvature(100.0));
    }

    use super::*;

    #[test]
    fn default_circuit_has_its_published_length_and_closes() {
        let track = Track::default_circuit();
        assert!((track.length() - 2941.654).abs() < 1e-3, "{}", track.length());
        let line = track.centre_line(0.25);
        let (x, y) = *line.last().unwrap();
        assert!(x.hypot(y) < 0.5, "closure gap {} m", x.hypot(y));
    }

    #[test]
    fn curvature_is_linear_inside_a_segment_and_wraps() {
        let track = Track::from_segments("t", vec![Segment { length: 10.0, k0: 0.0, k1: 0.1 }, Segment { length: 10.0, k0: 0.1, k1: 0.1 }])
            .unwrap();
        assert!((track.curvature(5.0) - 0.05).abs() < 1e-12);
        assert!((track.curvature(15.0) - 0.1).abs() < 1e-12);
        assert!((track.curvature(25.0) - 0.05).abs() < 1e-12);
    }

    #[test]
    fn tumftm_circle_gives_its_curvature() {
        let radius = 100.0;
        let n = 400;
        let mut csv = String::from("# x_m,y_m,w_tr_right_m,w_tr_left_m\n");
        for i in 0..n {
            let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            csv.push_str(&format!("{},{},5.0,5.0\n", radius * a.cos(), radius * a.sin()));
        }
        let track = Track::from_tumftm_csv("circle", &csv, 10.0).unwrap();
        assert!((track.length() - 2.0 * std::f64::consts::PI * radius).abs() < 0.1);
        for s in [0.0, 100.0, 333.0] {
            assert!((track.curvature(s) - 1.0 / radius).abs() < 1e-4, "{}", track.curvature(s));
        }
    }

    #[test]
    fn tumftm_rejects_garbage_with_the_line() {
        let err = Track::from_tumftm_csv("bad", "# x_m,y_m\n0,0\n1,x\n", 5.0).unwrap_err();
        assert!(err.to_string().contains("line 3"), "{err}");
    }
}
