// vdbslab: progress reporting and cancellation for long operations.
//
// We reuse OpenVDB's interrupter interface (openvdb::util::NullInterrupter) so that a host tool
// can pass the same object to OpenVDB's tools and to ours.
#pragma once

#include <openvdb/util/NullInterrupter.h>

#include <vdbslab/util/Error.h>

namespace vdbslab {

using Interrupter = openvdb::util::NullInterrupter;

/// Reports progress and throws InterruptedError when the interrupter asks to stop.
inline void checkInterrupt(Interrupter* interrupter, int percent = -1)
{
    if (interrupter && interrupter->wasInterrupted(percent)) throw InterruptedError();
}

} // namespace vdbslab
