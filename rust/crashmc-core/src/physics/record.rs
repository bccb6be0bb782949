//! `record!` declares a plain struct of fields together with its field names, so that the
//! batch drivers and the Python binding address fields by the one list of names defined here.
//! A field is an `f64` by default, or any [`crate::simd::lanes::Real`] (a lane group) for the
//! generic kernels.

macro_rules! record {
    ($(#[$meta:meta])* pub struct $name:ident { $($(#[$fmeta:meta])* $field:ident),* $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        #[allow(non_snake_case)]
        pub struct $name<T = f64> { $($(#[$fmeta])* pub $field: T),* }

        impl<T: Copy> $name<T> {
            /// The fields as an array, in field order.
            #[inline(always)]
            pub fn to_array(&self) -> [T; [$(stringify!($field)),*].len()] { [$(self.$field),*] }

            /// Builds the record from an array in field order.
            #[inline(always)]
            #[allow(non_snake_case)]
            pub fn from_array(a: &[T; [$(stringify!($field)),*].len()]) -> Self {
                let [$($field),*] = *a;
                Self { $($field),* }
            }

            /// Stores the fields into the first slots of `out`, in field order, one store per
            /// field (a copy of `to_array()` of lane groups is a `memcpy` call).
            #[inline(always)]
            pub fn write_to(&self, out: &mut [T]) {
                let out = &mut out[..[$(stringify!($field)),*].len()];
                let mut k = 0;
                $(out[k] = self.$field; k += 1;)*
                let _ = k; // (the last increment is unused)
            }

            /// `f` applied to every field. Straight-line code, one call per field: a loop
            /// over `to_array()` of lane groups let LLVM vectorize across the fields, with
            /// gathers and scatters.
            #[inline(always)]
            pub fn map(self, f: impl Fn(T) -> T) -> Self {
                Self { $($field: f(self.$field)),* }
            }

            /// `f` folded over the fields in order, straight-line like [`Self::map`].
            #[inline(always)]
            pub fn fold<A>(&self, init: A, f: impl Fn(A, T) -> A) -> A {
                let acc = init;
                $(let acc = f(acc, self.$field);)*
                acc
            }
        }

        impl<T: crate::simd::lanes::Real> $name<T> {
            /// Where every field is finite, tested as Σ v·0 ≥ 0: v·0 is ±0 for a finite v and
            /// NaN for ±inf or NaN. Arithmetic, not a chain of `is_finite` tests: for lane
            /// groups LLVM rebuilt that chain's mask lane by lane (about 200 mask instructions
            /// per crash3 lane group).
            #[inline(always)]
            pub fn all_finite(&self) -> T::Mask {
                self.fold(T::zero(), |s, v| s + v * 0.0).ge(T::zero())
            }
        }

        impl $name<f64> {
            /// Field names, in declaration order (the column order of batch calls).
            pub const NAMES: [&'static str; [$(stringify!($field)),*].len()] = [$(stringify!($field)),*];
            /// Number of fields.
            pub const LEN: usize = Self::NAMES.len();

            /// Every field NaN: the output of an invalid sample (§10).
            #[inline(always)]
            pub fn nan() -> Self { Self { $($field: f64::NAN),* } }

            /// Applies [`crate::kernel::status::overflow_guard`] to this result.
            #[inline(always)]
            pub fn checked(self, status: crate::Status) -> (Self, crate::Status) {
                let (a, s) = crate::kernel::status::overflow_guard(self.to_array(), status);
                (Self::from_array(&a), s)
            }
        }
    };
}
