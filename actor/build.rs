// Same libtorch rpath and CUDA-link handling as the learner: one copy of the logic.
include!("../learner/build.rs");
