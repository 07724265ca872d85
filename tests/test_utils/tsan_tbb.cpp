// Linked into every test program of the ThreadSanitizer build (SEMFUSE_TSAN) only.
//
// libtbb is not instrumented, so TSan cannot see how TBB hands work between its threads: it
// reports TBB's own partitioner (oneTBB 2021, partitioner.h check_being_stolen) and every
// parallel_for body as racing with the thread that waits for it. Here TBB runs on the
// calling thread alone; what TSan checks is the threads semfuse makes itself (the pipeline's
// stages, the simulator's writer) and how they share data: queues, frame buffers, shared
// frames, counters, the run's control.
#include <tbb/global_control.h>

namespace {
const tbb::global_control kOneTbbThread(tbb::global_control::max_allowed_parallelism, 1);
}  // namespace
