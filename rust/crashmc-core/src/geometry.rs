//! Planar vector helpers and the collision matrix (MODEL.md §1-§2).

use nalgebra::{Matrix2, Vector2};

pub type Vec2 = Vector2<f64>;
pub type Mat2 = Matrix2<f64>;

/// perp(r) = (-r_y, r_x): the velocity of a point at r for a unit CCW yaw rate (§1).
#[inline(always)]
pub fn perp(r: &Vec2) -> Vec2 {
    Vec2::new(-r.y, r.x)
}

/// cross(a, b) = a_x b_y - a_y b_x (§1).
#[inline(always)]
pub fn cross(a: &Vec2, b: &Vec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// R(theta) v for a rotation given by (sin theta, cos theta) (§1).
#[inline(always)]
pub fn rotate(sin: f64, cos: f64, v: &Vec2) -> Vec2 {
    Vec2::new(cos * v.x - sin * v.y, sin * v.x + cos * v.y)
}

/// The unit vector (sin a, -cos a): the force on vehicle 1 coming from angle `a` (§4), and
/// the normal n for `a = theta_n` (§3).
#[inline(always)]
pub fn from_direction(sin: f64, cos: f64) -> Vec2 {
    Vec2::new(sin, -cos)
}

/// Velocity of a body point at r: V + omega perp(r) (§2).
#[inline(always)]
pub fn point_velocity(v: &Vec2, omega: f64, r: &Vec2) -> Vec2 {
    v + perp(r) * omega
}

/// The collision matrix K = (1/m1 + 1/m2) 1 + perp(r1)perp(r1)ᵀ/I1 + perp(r2)perp(r2)ᵀ/I2 (§2).
#[inline(always)]
pub fn collision_matrix(m1: f64, m2: f64, i1: f64, i2: f64, r1: &Vec2, r2: &Vec2) -> Mat2 {
    let p1 = perp(r1);
    let p2 = perp(r2);
    Mat2::identity() * (1.0 / m1 + 1.0 / m2) + p1 * p1.transpose() / i1 + p2 * p2.transpose() / i2
}

/// Kinetic energy of one vehicle, ½ m |V|² + ½ I ω² (§2).
#[inline(always)]
pub fn kinetic_energy(m: f64, i: f64, v: &Vec2, omega: f64) -> f64 {
    0.5 * (m * v.norm_squared() + i * omega * omega)
}
