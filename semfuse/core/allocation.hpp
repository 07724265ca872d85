#pragma once
/// Process-wide allocator tuning for the per-frame buffers of perception and fusion.

namespace semfuse::core {

/// glibc's malloc serves large blocks (a 848x480x15 score image is 24 MiB) with mmap and
/// returns them on free, so every frame faults its buffers in afresh (page faults were 14 %
/// of the pipeline's CPU). This raises the mmap threshold to its maximum (32 MiB on 64-bit)
/// and the trim threshold to 1 GiB, so freed buffers stay in the heap for the next frame.
/// Once per process; SEMFUSE_DEFAULT_MALLOC in the environment leaves the defaults (for
/// measuring the difference). Returns whether the settings were applied.
bool keepLargeAllocationsInHeap();

}  // namespace semfuse::core
