#pragma once
/// Process-wide allocator tuning for the per-frame buffers of perception and fusion, and the
/// activations of a training step.

namespace semfuse::core {

/// Blocks up to this size come from the heap (512 MiB).
inline constexpr int kHeapAllocationLimit = 512 << 20;

/// glibc's malloc serves large blocks (a 848x480x15 score image is 24 MiB; one activation of
/// SalsaNext width 0.25 at 1024x128, batch 8, is 32 MiB) with mmap and returns them on free,
/// so every frame or training step faults its buffers in afresh: page faults were 14 % of the
/// pipeline's CPU, and at 32 MiB and above they made a 1024x128 training step 5x slower than
/// its pixels predict (this machine's faults are slow: a 128 MiB block freshly mapped costs
/// 0.29 s, from the heap 2 ms). This raises the mmap threshold to kHeapAllocationLimit and
/// the trim threshold to 1 GiB, so freed buffers stay in the heap for the next use.
/// Once per process; SEMFUSE_DEFAULT_MALLOC in the environment leaves the defaults (for
/// measuring the difference). Returns whether the settings were applied.
bool keepLargeAllocationsInHeap();

}  // namespace semfuse::core
