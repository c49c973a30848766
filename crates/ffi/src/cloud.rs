//! Point clouds and voxel grids in the C ABI: a depth sensor's obstacles, a frame at a time, double-buffered.
//!
//! The caller makes a cloud once ([`wa_cloud_new`]: its capacity fixes every buffer), gives one to the controller
//! ([`wa_add_cloud`]) and keeps another. Each frame, on its own thread, it fills its cloud from the sensor's buffer
//! ([`wa_cloud_set_points`], [`wa_cloud_set_voxels`]: O(n), no allocation) and then, on the control thread between
//! two ticks, exchanges it with the controller's ([`wa_swap_cloud`]: O(1), no allocation, no copy): the controller
//! ticks on the new frame and the caller's handle now holds the old one, ready to be filled. A cloud handle is not
//! thread-safe (one thread at a time); a cloud is never shared between the caller and the controller.

use std::ffi::c_char;
use std::io::Write;

use nalgebra::Vector3;
use wholearm_core::world::cloud::MAX_CLOUD_POINTS;
use wholearm_core::world::set::MAX_CLOUDS;
use wholearm_core::world::{CloudError, CloudId, CloudSettings, PointCloud, VoxelGrid};

use crate::{WA_ERR_INVALID, WA_ERR_NULL, WA_ERR_SIZE, WA_OK, WaController, creation_failed, guard, text, with};

/// Most points a cloud made by [`wa_cloud_new`] may hold (its `capacity`).
pub const WA_MAX_CLOUD_POINTS: u64 = 16_000_000;

/// Most clouds a controller holds ([`wa_add_cloud`]).
pub const WA_MAX_CLOUDS: u32 = 8;

const _: () = assert!(WA_MAX_CLOUDS as usize == MAX_CLOUDS && WA_MAX_CLOUD_POINTS as usize == MAX_CLOUD_POINTS);

/// A point cloud or voxel grid: one sensor frame in a hashed grid, with buffers of fixed capacity (opaque).
pub struct WaCloud {
    cloud: PointCloud,
    error: [u8; 256],
    error_len: usize,
}

impl WaCloud {
    /// Keeps an error text in the handle's fixed buffer (no allocation) and returns `code`.
    fn fail(&mut self, code: i32, e: &CloudError) -> i32 {
        let mut cursor = std::io::Cursor::new(&mut self.error[..]);
        let _ = write!(cursor, "{e}");
        self.error_len = cursor.position() as usize;
        code
    }
}

/// Makes a cloud named `name` (UTF-8, for errors and logs; may be null) that holds frames of up to `capacity`
/// points (1 to `WA_MAX_CLOUD_POINTS`; about 48 bytes a point, all allocated now). `point_radius` (m): the ball each
/// point stands for; `cell_size` (m): the grid's cell; `per_capsule`: most points kept per arm capsule, each a row
/// (1–8); `spacing` (m): least distance between two points kept for a capsule. A 0 (or NaN) argument takes its
/// default (0.005 m, 0.1 m, 3, 0.03 m). On success `*out` is the handle (free it with [`wa_cloud_free`]); on
/// failure `WA_ERR_INVALID` and the text in `wa_last_error(NULL, ..)`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_cloud_new(
    name: *const c_char,
    capacity: usize,
    point_radius: f64,
    cell_size: f64,
    per_capsule: u32,
    spacing: f64,
    out: *mut *mut WaCloud,
) -> i32 {
    guard(|| {
        if out.is_null() {
            return WA_ERR_NULL;
        }
        let name = if name.is_null() {
            "cloud"
        } else {
            match text(name) {
                Ok(n) => n,
                Err(code) => return code,
            }
        };
        let d = CloudSettings::default();
        let or = |v: f64, default: f64| if v == 0.0 || v.is_nan() { default } else { v };
        let settings = CloudSettings {
            point_radius: or(point_radius, d.point_radius),
            cell_size: or(cell_size, d.cell_size),
            per_capsule: if per_capsule == 0 { d.per_capsule } else { per_capsule as usize },
            spacing: or(spacing, d.spacing),
        };
        match PointCloud::with_capacity(name, capacity, settings) {
            Ok(cloud) => {
                let handle = Box::new(WaCloud { cloud, error: [0; 256], error_len: 0 });
                unsafe { *out = Box::into_raw(handle) };
                WA_OK
            }
            Err(e) => creation_failed(WA_ERR_INVALID, e.to_string()),
        }
    })
}

/// Frees a cloud (null is allowed). A cloud given to a controller with [`wa_add_cloud`] is the controller's.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_cloud_free(cloud: *mut WaCloud) {
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        if !cloud.is_null() {
            drop(unsafe { Box::from_raw(cloud) });
        }
    }));
}

fn with_cloud(cloud: *mut WaCloud, f: impl FnOnce(&mut WaCloud) -> i32) -> i32 {
    guard(|| match unsafe { cloud.as_mut() } {
        Some(c) => f(c),
        None => WA_ERR_NULL,
    })
}

/// A new frame: `count` points at `xyz` (3 doubles each, x y z, base frame, m), a buffer the caller owns and keeps.
/// No allocation. Non-finite points (a sensor's no-return) and points beyond ±10 km are skipped
/// ([`wa_cloud_len`] counts the rest). More usable points than the capacity is `WA_ERR_SIZE` and leaves the
/// previous frame; the text is [`wa_cloud_last_error`]'s.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_cloud_set_points(cloud: *mut WaCloud, xyz: *const f64, count: usize) -> i32 {
    with_cloud(cloud, |c| {
        if xyz.is_null() && count > 0 {
            return WA_ERR_NULL;
        }
        let Some(n) = count.checked_mul(3) else { return WA_ERR_SIZE };
        let xyz = if count == 0 { &[][..] } else { unsafe { std::slice::from_raw_parts(xyz, n) } };
        match c.cloud.set_xyz(xyz) {
            Ok(()) => WA_OK,
            Err(e) => c.fail(WA_ERR_SIZE, &e),
        }
    })
}

/// A new frame from a voxel occupancy grid: `occupied[x + dims[0] (y + dims[1] z)]` non-zero for an occupied
/// voxel (a buffer of `dims[0] dims[1] dims[2]` bytes the caller owns), voxel (x, y, z) centred at
/// `origin + size (x + ½, y + ½, z + ½)` (base frame, m). The cloud keeps the centres of the surface voxels, each a
/// ball through the voxel's corners. No allocation. Too many surface voxels for the capacity is `WA_ERR_SIZE`; a
/// non-finite origin or size is `WA_ERR_INVALID` (the previous frame stays).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_cloud_set_voxels(
    cloud: *mut WaCloud,
    origin: *const f64,
    size: f64,
    dims: *const usize,
    occupied: *const u8,
) -> i32 {
    with_cloud(cloud, |c| {
        if origin.is_null() || dims.is_null() || occupied.is_null() {
            return WA_ERR_NULL;
        }
        let o = unsafe { std::slice::from_raw_parts(origin, 3) };
        let d = unsafe { std::slice::from_raw_parts(dims, 3) };
        let Some(n) = d[0].checked_mul(d[1]).and_then(|n| n.checked_mul(d[2])) else {
            return c.fail(WA_ERR_SIZE, &CloudError { name: c.cloud.name().into(), reason: format!("dims = {d:?}") });
        };
        let grid = VoxelGrid {
            origin: Vector3::new(o[0], o[1], o[2]),
            size,
            dims: [d[0], d[1], d[2]],
            occupied: unsafe { std::slice::from_raw_parts(occupied, n) },
        };
        match c.cloud.set_voxels(&grid) {
            Ok(()) => WA_OK,
            Err(e) if e.reason.contains("capacity") => c.fail(WA_ERR_SIZE, &e),
            Err(e) => c.fail(WA_ERR_INVALID, &e),
        }
    })
}

/// Points in the cloud's current frame (0 for a null handle).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_cloud_len(cloud: *const WaCloud) -> usize {
    std::panic::catch_unwind(|| unsafe { cloud.as_ref() }.map_or(0, |c| c.cloud.len())).unwrap_or(0)
}

/// Points of the cloud's last frame that were skipped (not finite, or beyond ±10 km).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_cloud_skipped(cloud: *const WaCloud) -> usize {
    std::panic::catch_unwind(|| unsafe { cloud.as_ref() }.map_or(0, |c| c.cloud.skipped())).unwrap_or(0)
}

/// The text of the cloud's last error into `buf` (NUL-terminated, cut to `len`); returns the text's full length.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_cloud_last_error(cloud: *const WaCloud, buf: *mut c_char, len: usize) -> i32 {
    guard(|| {
        let Some(c) = (unsafe { cloud.as_ref() }) else { return WA_ERR_NULL };
        crate::copy_text(&c.error[..c.error_len], buf, len)
    })
}

/// Gives the cloud `*cloud` to the controller (it becomes the controller's: `*cloud` is set to NULL) as obstacle
/// cloud number `*index`; at most `WA_MAX_CLOUDS` (else `WA_ERR_SIZE`). Allocates: call it at set-up. Clouds stay
/// through `wa_set_obstacles`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_add_cloud(
    controller: *mut WaController,
    cloud: *mut *mut WaCloud,
    index: *mut usize,
) -> i32 {
    with(controller, |c| {
        if cloud.is_null() || index.is_null() || unsafe { (*cloud).is_null() } {
            return WA_ERR_NULL;
        }
        if c.obstacles.clouds().len() >= MAX_CLOUDS {
            c.set_error(format_args!("clouds: a controller holds at most WA_MAX_CLOUDS = {MAX_CLOUDS}"));
            return WA_ERR_SIZE;
        }
        let handle = unsafe { Box::from_raw(*cloud) };
        unsafe { *cloud = std::ptr::null_mut() };
        match c.obstacles.add_cloud(handle.cloud) {
            Ok(id) => {
                unsafe { *index = id.0 };
                WA_OK
            }
            Err(e) => {
                c.set_error(format_args!("{e}"));
                WA_ERR_SIZE
            }
        }
    })
}

/// Exchanges the controller's cloud `index` with the frame in `frame` (O(1): no allocation, no copy of points):
/// the next tick uses the new frame, and `frame` holds the controller's previous one. Call it on the control
/// thread, between ticks. An index past the controller's clouds is `WA_ERR_SIZE`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn wa_swap_cloud(controller: *mut WaController, index: usize, frame: *mut WaCloud) -> i32 {
    with(controller, |c| {
        let Some(f) = (unsafe { frame.as_mut() }) else { return WA_ERR_NULL };
        match c.obstacles.swap_cloud(CloudId(index), &mut f.cloud) {
            Ok(()) => WA_OK,
            Err(_) => WA_ERR_SIZE,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_arguments_take_the_defaults_and_bad_ones_are_refused() {
        let mut c: *mut WaCloud = std::ptr::null_mut();
        assert_eq!(unsafe { wa_cloud_new(std::ptr::null(), 10, 0.0, 0.0, 0, 0.0, &mut c) }, WA_OK);
        assert_eq!(unsafe { &*c }.cloud.settings(), &CloudSettings::default());
        unsafe { wa_cloud_free(c) };
        let code = unsafe { wa_cloud_new(std::ptr::null(), 10, -1.0, 0.0, 0, 0.0, &mut c) };
        assert_eq!(code, WA_ERR_INVALID);
    }
}
