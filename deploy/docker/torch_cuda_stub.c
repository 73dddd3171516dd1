/*
 * An empty stand-in for libtorch_cuda.so, for the CPU-only images (built by build-images.sh).
 *
 * learner/build.rs links libtorch_cuda with --no-as-needed (so that tch sees CUDA on a GPU build
 * machine), so the release binaries carry DT_NEEDED libtorch_cuda.so, and through it the CUDA
 * libraries of the wheel (cuBLAS, cuDNN, NCCL, cuFFT, ... about 3.5 GB). The binaries reference
 * no symbol of libtorch_cuda itself (checked: `nm -D --undefined-only` of wbc and wbc-actor
 * against libtorch_cuda's exports: none); the real library only registers the CUDA backend from
 * its static constructors. This stub satisfies the DT_NEEDED entry. It is linked against
 * libtorch_cpu.so and libc10.so (--no-as-needed), as the real one is, in case a binary reaches
 * libtorch only through this dependency (a debug test binary did). With the stub,
 * tch::Cuda::is_available() is false, which is what these images are for.
 */
