//! The pieces the house's stages hand each other: floor rectangles (the layout's, the
//! placement's, the builder's quads), placed furniture items (placement to builder) and sRGB
//! colours as linear material factors.

use nalgebra::Matrix4;

/// A floor rectangle: x from `x0` to `x1`, z from `z0` to `z1`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Rect {
    pub x0: f32,
    pub z0: f32,
    pub x1: f32,
    pub z1: f32,
}

/// A furniture item placed in a room: its category and name, its room, where it stands and its
/// slot's size (m).
pub(super) struct Placed {
    pub category: String,
    pub name: String,
    pub room: String,
    /// world_from_item: item frame as in `furniture_boxes`
    pub m: Matrix4<f32>,
    pub w: f32,
    pub d: f32,
    pub h: f32,
}

/// An sRGB colour as the linear RGBA factor a material takes.
pub(super) fn srgb(r: u8, g: u8, b: u8) -> [f32; 4] {
    let f = |c: u8| {
        let c = c as f32 / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    [f(r), f(g), f(b), 1.0]
}
