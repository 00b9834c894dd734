//! The degrees of freedom of a body-frame wrench, in the one order used everywhere.

use std::fmt;

/// A degree of freedom of the body-frame wrench. The order is the wrench order used everywhere:
/// `[surge, sway, heave, roll, pitch, yaw]` = `[Fx, Fy, Fz, Mx, My, Mz]` in N and N·m.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Dof {
    Surge,
    Sway,
    Heave,
    Roll,
    Pitch,
    Yaw,
}

impl Dof {
    pub const ALL: [Dof; 6] = [
        Dof::Surge,
        Dof::Sway,
        Dof::Heave,
        Dof::Roll,
        Dof::Pitch,
        Dof::Yaw,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Dof::Surge => "surge",
            Dof::Sway => "sway",
            Dof::Heave => "heave",
            Dof::Roll => "roll",
            Dof::Pitch => "pitch",
            Dof::Yaw => "yaw",
        }
    }

    /// Row of this DOF in the 6-DOF wrench.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Unit of this DOF's wrench component.
    pub fn unit(self) -> &'static str {
        if self.index() < 3 {
            "N"
        } else {
            "N·m"
        }
    }

    pub fn parse(s: &str) -> Option<Dof> {
        Dof::ALL.into_iter().find(|d| d.name() == s)
    }
}

impl fmt::Display for Dof {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
