//! Planar vector helpers and the collision matrix (docs/model.md §1-§2), generic over [`Real`] so
//! that one source serves one sample and a lane group.

use crate::simd::lanes::Real;
use nalgebra::{Matrix2, Vector2};

pub type Vec2<T = f64> = Vector2<T>;
pub type Mat2<T = f64> = Matrix2<T>;

/// perp(r) = (-r_y, r_x): the velocity of a point at r for a unit CCW yaw rate (§1).
#[inline(always)]
pub fn perp<T: Real>(r: &Vec2<T>) -> Vec2<T> {
    Vec2::new(-r.y, r.x)
}

/// cross(a, b) = a_x b_y - a_y b_x (§1).
#[inline(always)]
pub fn cross<T: Real>(a: &Vec2<T>, b: &Vec2<T>) -> T {
    a.x * b.y - a.y * b.x
}

/// R(theta) v for a rotation given by (sin theta, cos theta) (§1).
#[inline(always)]
pub fn rotate<T: Real>(sin: T, cos: T, v: &Vec2<T>) -> Vec2<T> {
    Vec2::new(cos * v.x - sin * v.y, sin * v.x + cos * v.y)
}

/// The unit vector (sin a, -cos a): the force on vehicle 1 coming from angle `a` (§4), and
/// the normal n for `a = theta_n` (§3).
#[inline(always)]
pub fn from_direction<T: Real>(sin: T, cos: T) -> Vec2<T> {
    Vec2::new(sin, -cos)
}

/// Velocity of a body point at r: V + omega perp(r) (§2).
#[inline(always)]
pub fn point_velocity<T: Real>(v: &Vec2<T>, omega: T, r: &Vec2<T>) -> Vec2<T> {
    v + perp(r) * omega
}

/// 1/m1, 1/m2, 1/I1, 1/I2 of a sample, computed once: every later division by a mass or a
/// moment of inertia is a multiply (a lane group's divide costs about 16 cycles here, its
/// multiply half of one; `profile mc`).
#[derive(Clone, Copy, Debug)]
pub struct InverseMasses<T> {
    pub m1: T,
    pub m2: T,
    pub i1: T,
    pub i2: T,
}

/// m2 = +inf: the second body is a rigid barrier, of infinite mass and yaw inertia (its
/// inverse mass and inverse inertia are 0, so it takes any impulse without moving).
#[inline(always)]
pub fn barrier<T: Real>(m2: T) -> T::Mask {
    m2.ge(T::splat(f64::INFINITY))
}

/// A mass that passes the finite-input test where it is a barrier's +inf.
#[inline(always)]
pub fn finite_mass<T: Real>(m2: T) -> T {
    T::select(barrier(m2), T::one(), m2)
}

impl<T: Real> InverseMasses<T> {
    #[inline(always)]
    pub fn new(m1: T, m2: T, i1: T, i2: T) -> Self {
        InverseMasses { m1: m1.rdiv(1.0), m2: m2.rdiv(1.0), i1: i1.rdiv(1.0), i2: i2.rdiv(1.0) }
    }
}

/// The collision matrix K = (1/m1 + 1/m2) 1 + perp(r1)perp(r1)ᵀ/I1 + perp(r2)perp(r2)ᵀ/I2 (§2).
#[inline(always)]
pub fn collision_matrix<T: Real>(inv: &InverseMasses<T>, r1: &Vec2<T>, r2: &Vec2<T>) -> Mat2<T> {
    let p1 = perp(r1);
    let p2 = perp(r2);
    Mat2::identity() * (inv.m1 + inv.m2) + p1 * p1.transpose() * inv.i1 + p2 * p2.transpose() * inv.i2
}

/// Solves K x = b for a 2x2 K by Cramer's rule (K is symmetric positive definite here, §2).
#[inline(always)]
pub fn solve2<T: Real>(k: &Mat2<T>, b: &Vec2<T>) -> Vec2<T> {
    let det = k.m11 * k.m22 - k.m12 * k.m21;
    Vec2::new((k.m22 * b.x - k.m12 * b.y) / det, (k.m11 * b.y - k.m21 * b.x) / det)
}

/// Kinetic energy of one vehicle, ½ m |V|² + ½ I ω² (§2).
#[inline(always)]
pub fn kinetic_energy<T: Real>(m: T, i: T, v: &Vec2<T>, omega: T) -> T {
    (m * v.dot(v) + i * omega * omega) * 0.5
}
