//! `act` allocates nothing: a counting global allocator around 1000 control steps.
//! Counted per thread: the test harness's own threads allocate meanwhile.
mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use wbc_deploy::{Policy, Pose, Quat};

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

fn allocs() -> usize {
    ALLOCS.with(|c| c.get())
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn act_and_forward_do_not_allocate() {
    let mut p = Policy::load(common::data_dir("norm")).unwrap();
    let mut s = p.new_state();
    s.ee_target = Pose::new([0.7, 0.1, 0.5], Quat::IDENTITY);
    let mut out = vec![0f32; p.action_dim()];
    let obs = vec![0.1f32; p.obs_dim()];
    let before = allocs();
    assert!(
        before > 0,
        "loading allocated on this thread, so the counter works"
    );
    let mut sum = 0.0;
    for i in 0..1000 {
        s.base_ang_vel[0] = i as f64 * 1e-3;
        sum += p.try_act(&s).unwrap()[0];
        p.forward(&obs, &mut out);
    }
    let after = allocs();
    assert!(sum.is_finite());
    assert_eq!(
        after - before,
        0,
        "allocations during 1000 act + forward calls"
    );
}
