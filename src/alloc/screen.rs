//! The node's input screening of a desired wrench, without ROS: a wrench that is not finite,
//! or that is given in a frame other than the body frame, is not allocated. The running node
//! (`ros::supervisor`) and `thrust_allocator replay` share this one rule.

/// Field names of the wrench message's components, in `[Fx, Fy, Fz, Mx, My, Mz]` order.
pub const WRENCH_FIELDS: [&str; 6] = [
    "force.x", "force.y", "force.z", "torque.x", "torque.y", "torque.z",
];

/// Why a wrench `[Fx, Fy, Fz, Mx, My, Mz]` received in `frame_id` must not be allocated by a
/// vehicle whose `body_frame` is `body`, if it must not. An empty `frame_id` is accepted.
pub fn screen_wrench(wrench: &[f64; 6], frame_id: &str, body: &str) -> Result<(), String> {
    if let Some(i) = wrench.iter().position(|v| !v.is_finite()) {
        return Err(format!(
            "{} is {}, not a finite number",
            WRENCH_FIELDS[i], wrench[i]
        ));
    }
    if !frame_id.is_empty() && frame_id != body {
        return Err(format!(
            "frame_id '{frame_id}' is not the body frame '{body}' (parameter body_frame)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn screening_accepts_the_body_frame_and_an_empty_frame() {
        assert_eq!(screen_wrench(&[1.0; 6], "base_link", "base_link"), Ok(()));
        assert_eq!(screen_wrench(&[1.0; 6], "", "base_link"), Ok(()));
    }

    #[test]
    fn screening_rejects_a_non_finite_component_naming_it() {
        let mut w = [0.0; 6];
        w[4] = f64::NAN;
        let e = screen_wrench(&w, "base_link", "base_link").unwrap_err();
        assert_eq!(e, "torque.y is NaN, not a finite number");
    }

    #[test]
    fn screening_rejects_another_frame_naming_both() {
        let e = screen_wrench(&[0.0; 6], "odom", "base_link").unwrap_err();
        assert!(e.contains("'odom'") && e.contains("'base_link'"), "{e}");
    }
}
