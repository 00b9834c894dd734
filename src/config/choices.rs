//! The choices a parameter can name, as enums: a typo fails at load time and the error lists
//! the valid spellings.

use std::fmt;

macro_rules! choice_enum {
    ($(#[$doc:meta])* $name:ident { $($(#[$vdoc:meta])* $variant:ident => $text:literal),+ $(,)? }) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $name { $($(#[$vdoc])* $variant),+ }
        impl $name {
            pub const ALL: &'static [$name] = &[$($name::$variant),+];
            pub fn as_str(self) -> &'static str { match self { $($name::$variant => $text),+ } }
            pub fn parse(s: &str) -> Option<$name> { $name::ALL.iter().copied().find(|v| v.as_str() == s) }
            /// The valid spellings, for error messages.
            pub fn choices() -> String { $name::ALL.iter().map(|v| v.as_str()).collect::<Vec<_>>().join(" | ") }
        }
        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result { f.write_str(self.as_str()) }
        }
    };
}

choice_enum! {
    /// Allocation method (see the crate docs and docs/methods.md for each).
    Method {
        /// Constrained QP (paper eq. 4–5) solved by Clarabel.
        Qp => "qp",
        /// The same QP solved exactly by the dense active-set method in [`crate::alloc::wls`].
        Wls => "wls",
        /// Weighted generalised inverse (eq. 8–10).
        Pseudoinverse => "pseudoinverse",
        /// Singular value decomposition (eq. 11–16).
        Svd => "svd",
        /// Walsh matrix (eq. 17–23), for symmetric 4-thruster groups.
        Walsh => "walsh",
    }
}

choice_enum! {
    /// How `pseudoinverse`, `svd` and `walsh` keep thrust within limits.
    SaturationPolicy {
        /// Clamp each thruster to its limits (direction of the wrench may change).
        Clip => "clip",
        /// Scale the whole thrust vector by one factor, keeping the wrench direction.
        Scale => "scale",
        /// Redistributed pseudo-inverse: fix saturated thrusters, re-solve with the rest.
        Redistribute => "redistribute",
    }
}

choice_enum! {
    /// What the allocator does with a thrust inside a thruster's dead band.
    DeadbandPolicy {
        /// Report it honestly: the thruster gives 0 N, and the achieved wrench and the
        /// residuals say so. The thrust is not changed.
        Ignore => "ignore",
        /// Move the thrust along the null space of T so that the thrusters inside their bands
        /// go to zero and the others take their part, the wrench unchanged, with a hysteresis
        /// ([`crate::alloc::deadband`]); where the others cannot, as `ignore`.
        Nullspace => "nullspace",
    }
}
