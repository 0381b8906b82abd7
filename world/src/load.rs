//! Pallets and the boxes they carry: EPAL pallets, layer patterns, explicit boxes.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::geometry::PoseConfig;

/// EPAL (EUR 1) pallet: length (m), along the pallet's x axis.
pub const EPAL_LENGTH: f64 = 1.2;
/// EPAL pallet width (m), along y. The thesis' EPAL-3 section is 1.2 x 1.0 m.
pub const EPAL_WIDTH: f64 = 1.0;
/// EPAL pallet height (m).
pub const EPAL_HEIGHT: f64 = 0.144;

/// The chapter 1 box: 0.24 x 0.16 x 0.32 m (length, width, height).
pub const THESIS_CH1_BOX: [f64; 3] = [0.24, 0.16, 0.32];
/// The chapter 4 cardboard box: 0.315 x 0.23 x 0.2 m.
pub const THESIS_CH4_BOX: [f64; 3] = [0.315, 0.23, 0.2];
/// Mass of an empty chapter 4 box (kg), physics-model.md.
pub const CH4_EMPTY_BOX_MASS: f64 = 0.25;
/// Mass of a heavy chapter 4 box (kg), thesis §4.3.1.
pub const CH4_HEAVY_BOX_MASS: f64 = 1.6;
/// Most boxes a scenario may hold (the thesis' largest load is 168): keeps layout and the
/// pairwise overlap check bounded.
pub const MAX_BOXES: usize = 5000;
/// Default gap between neighbouring boxes in a layer (m): 5 mm as in the planning brief.
pub const DEFAULT_BOX_GAP: f64 = 0.005;

fn default_pallet_size() -> [f64; 3] {
    [EPAL_LENGTH, EPAL_WIDTH, EPAL_HEIGHT]
}

/// A pallet and its load. The pallet frame has its origin at the centre of the pallet's bottom
/// face, x along its length, z up; boxes sit on its top face.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PalletConfig {
    /// Unique name ("source", "destination", "rack").
    pub name: String,
    /// `world_from_pallet`.
    #[serde(default)]
    pub pose: PoseConfig,
    /// Length, width, height (m). Default EPAL 1.2 x 1.0 x 0.144 m.
    #[serde(default = "default_pallet_size")]
    pub size: [f64; 3],
    /// Boxes stacked in identical layers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub load: Option<LoadConfig>,
    /// Boxes at explicit poses (any size), in addition to the load.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub boxes: Vec<BoxPlacement>,
}

impl PalletConfig {
    /// An EPAL pallet at `pose` with `load`.
    pub fn epal(name: &str, pose: PoseConfig, load: Option<LoadConfig>) -> Self {
        PalletConfig {
            name: name.to_string(),
            pose,
            size: default_pallet_size(),
            load,
            boxes: Vec::new(),
        }
    }

    /// Height of the pallet's top face above its own origin (m).
    pub fn top(&self) -> f64 {
        self.size[2]
    }

    /// Every box on this pallet as (size, mass, `pallet_from_box` centre pose), load first
    /// (layer by layer, row by row), then the explicit boxes.
    pub fn box_placements(&self) -> Vec<BoxPlacement> {
        let mut out = Vec::new();
        if let Some(load) = &self.load {
            out.extend(load.placements(self.top()));
        }
        out.extend(self.boxes.iter().cloned());
        out
    }
}

/// One box: size, mass and where its centre is in the pallet frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxPlacement {
    /// Length, width, height (m).
    pub size: [f64; 3],
    /// Mass (kg).
    pub mass: f64,
    /// `pallet_from_box`: the box centre.
    pub pose: PoseConfig,
}

/// Identical layers of boxes in a rows x columns grid, centred on the pallet (plus `offset`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadConfig {
    /// Box length, width, height (m).
    pub box_size: [f64; 3],
    /// Box mass (kg).
    pub box_mass: f64,
    /// When true the box length runs along the pallet's y axis (the thesis' 4 x 7 layer of
    /// 0.24 x 0.16 m boxes on the 1.2 x 1.0 m pallet).
    #[serde(default)]
    pub turned: bool,
    /// Boxes along the pallet's x axis.
    pub columns: u32,
    /// Boxes along the pallet's y axis.
    pub rows: u32,
    /// Number of layers (0 = an empty pallet).
    pub layers: u32,
    /// Gap between neighbouring boxes in a layer (m).
    #[serde(default = "default_gap")]
    pub gap: f64,
    /// Offset of the layer centre from the pallet centre, in the pallet's x and y (m).
    #[serde(default)]
    pub offset: [f64; 2],
}

fn default_gap() -> f64 {
    DEFAULT_BOX_GAP
}

impl LoadConfig {
    /// The thesis chapter 1 load: 4 x 7 boxes of 0.24 x 0.16 x 0.32 m per layer.
    pub fn thesis_ch1(layers: u32) -> Self {
        LoadConfig {
            box_size: THESIS_CH1_BOX,
            // Not given by the thesis (it ignores dynamics); a plausible full carton.
            box_mass: 5.0,
            turned: true,
            columns: 7,
            rows: 4,
            layers,
            gap: DEFAULT_BOX_GAP,
            offset: [0.0, 0.0],
        }
    }

    /// Footprint of one box in the pallet's x and y (m).
    pub fn footprint(&self) -> [f64; 2] {
        if self.turned {
            [self.box_size[1], self.box_size[0]]
        } else {
            [self.box_size[0], self.box_size[1]]
        }
    }

    /// Size of one layer in the pallet's x and y (m).
    pub fn layer_extent(&self) -> [f64; 2] {
        let [fx, fy] = self.footprint();
        let span = |n: u32, f: f64| n as f64 * f + n.saturating_sub(1) as f64 * self.gap;
        [span(self.columns, fx), span(self.rows, fy)]
    }

    /// Number of boxes (saturating: validation rejects loads above `MAX_BOXES`).
    pub fn count(&self) -> usize {
        (self.columns as u64)
            .saturating_mul(self.rows as u64)
            .saturating_mul(self.layers as u64)
            .min(usize::MAX as u64) as usize
    }

    /// Box centres in the pallet frame, layer by layer (bottom first), row by row, column by column.
    pub fn placements(&self, pallet_top: f64) -> Vec<BoxPlacement> {
        let [fx, fy] = self.footprint();
        let [ex, ey] = self.layer_extent();
        let yaw = if self.turned {
            std::f64::consts::FRAC_PI_2
        } else {
            0.0
        };
        let mut out = Vec::with_capacity(self.count());
        for layer in 0..self.layers {
            let z = pallet_top + (layer as f64 + 0.5) * self.box_size[2];
            for row in 0..self.rows {
                let y = self.offset[1] - ey / 2.0 + fy / 2.0 + row as f64 * (fy + self.gap);
                for col in 0..self.columns {
                    let x = self.offset[0] - ex / 2.0 + fx / 2.0 + col as f64 * (fx + self.gap);
                    out.push(BoxPlacement {
                        size: self.box_size,
                        mass: self.box_mass,
                        pose: PoseConfig::at_yaw([x, y, z], yaw),
                    });
                }
            }
        }
        out
    }
}

/// Height of the first box on `pallets` (the thesis' box if there is none): what the rack
/// cell's default deposit pose is sized for.
pub fn first_box_height(pallets: &[PalletConfig]) -> f64 {
    pallets
        .iter()
        .flat_map(|p| p.box_placements())
        .map(|b| b.size[2])
        .next()
        .unwrap_or(THESIS_CH1_BOX[2])
}

/// Size of a box as a vector.
pub fn size_vector(size: [f64; 3]) -> Vector3<f64> {
    Vector3::new(size[0], size[1], size[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_layer_is_28_boxes_that_fit_the_epal_pallet() {
        let load = LoadConfig::thesis_ch1(6);
        assert_eq!(load.count(), 168);
        let [ex, ey] = load.layer_extent();
        assert!((ex - (7.0 * 0.16 + 6.0 * 0.005)).abs() < 1e-12);
        assert!((ey - (4.0 * 0.24 + 3.0 * 0.005)).abs() < 1e-12);
        assert!(ex <= EPAL_LENGTH && ey <= EPAL_WIDTH);
        let p = load.placements(EPAL_HEIGHT);
        assert_eq!(p.len(), 168);
        // Top layer centre height: 0.144 + 5.5 * 0.32.
        assert!((p[167].pose.xyz[2] - (0.144 + 5.5 * 0.32)).abs() < 1e-12);
        // Neighbours in a row are one footprint plus one gap apart.
        assert!((p[1].pose.xyz[0] - p[0].pose.xyz[0] - 0.165).abs() < 1e-12);
    }
}
