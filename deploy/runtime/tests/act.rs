//! `act` semantics on the committed smoke bundle: targets, the stored previous action, reset,
//! the checked variant and sanitising.
mod common;

use common::{data_dir, temp_dir, RandomBundle};
use wbc_deploy::{ObsGroup, Policy, Pose, Quat, StateError};

fn standing(policy: &Policy) -> wbc_deploy::RobotState {
    let mut s = policy.new_state();
    s.joint_pos
        .copy_from_slice(policy.default_joint_positions());
    s.base_pose = Pose::new([0.0, 0.0, 0.6], Quat::from_wxyz([0.99, 0.05, -0.02, 0.1]));
    s.base_ang_vel = [0.1, -0.2, 0.05];
    s.set_ee_pose_in_base(&Pose::new([0.6, 0.0, 0.4], Quat::IDENTITY));
    s.ee_target = Pose::new([0.8, 0.2, 0.7], Quat::from_wxyz([0.9, 0.0, 0.3, 0.1]));
    s
}

fn offset(policy: &Policy, g: ObsGroup) -> usize {
    let mut at = 0;
    for &(h, n) in policy.layout() {
        if h == g {
            return at;
        }
        at += n;
    }
    panic!("{g:?} not in the layout")
}

#[test]
fn act_is_forward_on_the_observation_then_clip_scale_offset() {
    let mut p = Policy::load(data_dir("smoke")).unwrap();
    let s = standing(&p);
    assert_eq!(p.last_targets(), p.default_joint_positions());
    let t1 = p.act(&s).to_vec();
    // The first step sees a zero previous action.
    let pa = offset(&p, ObsGroup::PrevActions);
    assert!(p.last_observation()[pa..pa + 18].iter().all(|v| *v == 0.0));
    let mut raw = vec![0f32; 18];
    p.forward(p.last_observation(), &mut raw);
    assert_eq!(raw, p.last_output());
    for i in 0..18 {
        let want = 0.5 * (raw[i] as f64).clamp(-100.0, 100.0) + p.default_joint_positions()[i];
        assert_eq!(t1[i], want);
    }
    // The second step sees the first action; observation() with it gives the same vector.
    let first = p.last_action().to_vec();
    let mut obs = vec![0f32; p.obs_dim()];
    assert_eq!(p.observation(&s, &first, &mut obs), 0);
    p.act(&s);
    assert_eq!(obs, p.last_observation());
    for (o, a) in p.last_observation()[pa..pa + 18].iter().zip(&first) {
        assert_eq!(*o, *a as f32);
    }
    // reset(): back to a zero previous action, default targets; same output as step one.
    p.reset();
    assert_eq!(p.last_targets(), p.default_joint_positions());
    assert!(p.last_action().iter().all(|a| *a == 0.0));
    assert_eq!(p.act(&s), t1.as_slice());
    assert_eq!(p.stats().steps, 3);
}

#[test]
fn clipping_uses_the_manifest_clip_and_per_joint_scale() {
    let dir = temp_dir("clip");
    let mut b = RandomBundle::alma_like(&[16]);
    b.output_gain = 50.0;
    b.action_clip = 0.7;
    b.action_scale = (0..18).map(|i| 0.1 + 0.05 * i as f64).collect();
    b.write(&dir);
    let mut p = Policy::load(&dir).unwrap();
    let s = standing(&p);
    let t = p.act(&s).to_vec();
    let raw = p.last_output().to_vec();
    assert!(
        raw.iter().any(|r| r.abs() > 0.7),
        "outputs should exceed the clip: {raw:?}"
    );
    for i in 0..18 {
        let a = (raw[i] as f64).clamp(-0.7, 0.7);
        assert_eq!(p.last_action()[i], a);
        let scale = p.action_scale()[i];
        assert!((scale - (0.1 + 0.05 * i as f64)).abs() < 1e-15);
        assert_eq!(t[i], scale * a + p.default_joint_positions()[i]);
    }
}

#[test]
fn try_act_refuses_bad_states_and_act_sanitises_like_training() {
    let mut p = Policy::load(data_dir("smoke")).unwrap();
    let mut s = standing(&p);
    s.joint_pos.pop();
    assert_eq!(
        p.try_act(&s).unwrap_err(),
        StateError::Length {
            field: "joint_pos",
            expected: 18,
            found: 17
        }
    );
    let mut s = standing(&p);
    s.base_lin_vel[1] = f64::NAN;
    assert_eq!(
        p.try_act(&s).unwrap_err(),
        StateError::NonFinite {
            field: "base_lin_vel"
        }
    );
    let mut z = standing(&p);
    z.ee_target.orientation = Quat::from_wxyz([0.0; 4]);
    assert_eq!(
        p.try_act(&z).unwrap_err(),
        StateError::NonFinite { field: "ee_target" }
    );
    assert_eq!(p.stats().steps, 0, "refused states do not step");
    // act() writes the NaN entry as 0 and counts it, as training does.
    p.act(&s);
    let v = offset(&p, ObsGroup::BaseLinVel);
    assert_eq!(p.last_observation()[v + 1], 0.0);
    assert_eq!(p.stats().sanitized_observations, 1);
    assert!(p.last_targets().iter().all(|t| t.is_finite()));
}

#[test]
fn base_frame_and_world_frame_end_effector_agree() {
    // ee given in the world vs. composed from the base pose: same observation; and a yaw of
    // the whole scene (base, ee, target) leaves the keypoint errors unchanged.
    let p = Policy::load(data_dir("smoke")).unwrap();
    let s = standing(&p);
    let mut w = s.clone();
    w.ee_pose = s
        .base_pose
        .compose(&Pose::new([0.6, 0.0, 0.4], Quat::IDENTITY));
    let (mut a, mut b) = (vec![0f32; 54], vec![0f32; 54]);
    p.observation(&s, &[0.0; 18], &mut a);
    p.observation(&w, &[0.0; 18], &mut b);
    assert_eq!(a, b);
    let yaw = Pose::new(
        [3.0, -1.0, 0.2],
        Quat::from_wxyz([0.8f64.cos(), 0.0, 0.0, 0.8f64.sin()]),
    );
    let mut r = s.clone();
    r.base_pose = yaw.compose(&s.base_pose);
    r.ee_pose = yaw.compose(&s.ee_pose);
    r.ee_target = yaw.compose(&s.ee_target);
    p.observation(&r, &[0.0; 18], &mut b);
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-6, "{a:?}\n{b:?}");
    }
}

#[test]
fn policy_can_move_to_a_control_thread() {
    fn send<T: Send + Clone>() {}
    send::<Policy>();
    let p = Policy::load(data_dir("smoke")).unwrap();
    let s = standing(&p);
    let mut q = p.clone();
    let t = std::thread::spawn(move || q.act(&s).to_vec())
        .join()
        .unwrap();
    assert_eq!(t.len(), 18);
}
