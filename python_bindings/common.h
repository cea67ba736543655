// vdbslab Python module: what the binding files share (GIL-aware interrupter, numpy helpers,
// conversions between OpenVDB math types and Python values).
#pragma once

#include <vdbslab/Volume.h>
#include <vdbslab/asset/Asset.h>
#include <vdbslab/render/TransferFunctionFile.h>
#include <vdbslab/segment/LumenSegmentation.h>
#include <vdbslab/slab/SlabSet.h>
#include <vdbslab/util/Interrupt.h>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace vdbslab::python {

namespace py = pybind11;

// ---- errors (errors.cpp) ---------------------------------------------------------------------

/// Registers vdbslab.Error and its subclasses and the C++ -> Python exception translator.
void bindErrors(py::module_& m);

// ---- interrupter -------------------------------------------------------------------------------

/// The Interrupter handed to the library while the GIL is released. On the thread that made the
/// Python call it periodically reacquires the GIL to call the progress callback
/// `progress(stage, percent)` and to run Python's signal handlers (PyErr_CheckSignals, which only
/// acts on the main thread): Ctrl-C, or an exception raised by the callback, makes it answer
/// "interrupted", the library throws InterruptedError, and `run()` re-raises the Python exception
/// (KeyboardInterrupt for Ctrl-C). Other threads (TBB workers) only read an atomic flag.
class PyInterrupter : public Interrupter
{
public:
    explicit PyInterrupter(py::object progress = py::none());
    ~PyInterrupter() override; // GIL held
    PyInterrupter(const PyInterrupter&) = delete;
    PyInterrupter& operator=(const PyInterrupter&) = delete;

    /// Names the stage reported to the callback and reports it at 0 % (GIL must be released).
    void stage(const char* name);
    /// Reports the current stage at 100 % (GIL must be released).
    void done();

    void start(const char*) override {} // OpenVDB tools' own stage names are not reported
    void end() override {}
    bool wasInterrupted(int percent = -1) override;

    /// Runs `f` with the GIL released; InterruptedError becomes the stored Python exception.
    template <typename F> auto run(F&& f) -> decltype(f())
    {
        try {
            py::gil_scoped_release nogil;
            return f();
        } catch (const InterruptedError&) {
            raise();
        }
    }

    /// Raises the stored Python exception (KeyboardInterrupt when none). GIL held.
    [[noreturn]] void raise();

private:
    bool poll(int percent, bool force); // owner thread, GIL released

    py::object mProgress;
    std::string mStage;
    std::thread::id mOwner;
    std::atomic<bool> mStop{false};
    int mLastPercent = -2;
    std::chrono::steady_clock::time_point mLastPoll;
    PyObject* mType = nullptr; ///< the Python exception that stopped us (owned references)
    PyObject* mValue = nullptr;
    PyObject* mTrace = nullptr;
};

// ---- numpy -------------------------------------------------------------------------------------

/// A numpy array that owns `data` (moved into a capsule: no copy).
template <typename T> py::array_t<T> adoptVector(std::vector<T>&& data, std::vector<py::ssize_t> shape)
{
    auto* owned = new std::vector<T>(std::move(data));
    py::capsule capsule(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
    return py::array_t<T>(std::move(shape), owned->data(), capsule);
}

/// A dense volume's HU as a (z, y, x) float32 array without copying (the volume's vector is moved).
py::array_t<float> adoptHu(CtVolume&& volume);

/// The (z, y, x) array `hu` (any real dtype; copied as float32) as a CtVolume.
CtVolume volumeFromArray(const py::array& hu, const openvdb::math::Mat4d& indexToWorld,
                         const std::string& source);

/// index_to_world from either a 4x4 matrix or spacing + origin (+ identity directions).
openvdb::math::Mat4d indexToWorldFrom(const py::object& indexToWorld, const py::object& spacing,
                                      const py::object& origin);

// ---- small conversions -------------------------------------------------------------------------

openvdb::Vec3d toVec3(const py::handle& value, const char* what);
py::tuple fromVec3(const openvdb::Vec3d& v);
py::tuple fromCoord(const openvdb::Coord& c);
py::tuple fromBBox(const openvdb::CoordBBox& b);  ///< ((x0, y0, z0), (x1, y1, z1)), inclusive
py::list fromMat4(const openvdb::math::Mat4d& m); ///< 4 rows of 4
/// Parses JSON text into Python objects (via the json module).
py::object fromJson(const std::string& text);
py::dict fromSegment(const SegmentInfo& s);
py::dict volumeDict(CtVolume&& volume); ///< {"hu", "dims", "spacing_mm", "index_to_world", "source"}

/// Axis as 0/1/2 or "x"/"y"/"z".
int toAxis(const py::handle& axis);

/// A path argument (str, bytes or os.PathLike) as the file system's text: os.fsdecode, so bytes
/// paths keep their name (str() of bytes would give "b'...'").
std::string pathText(const py::handle& path);

/// A renderer's `preset` argument: a preset name or a .json path (str or os.PathLike), or the
/// points themselves, a dict as the file holds ({"points": [[HU, r, g, b, opacity], ...], ...}) or
/// the list of points alone (render/TransferFunctionFile.h). InputError on a bad one.
TransferFunction transferFunctionArg(const py::object& preset);

/// A memory budget in GiB as bytes: ValueError unless in (0, 2^30] GiB (NaN and negative
/// included; a plain conversion of those is undefined).
std::uint64_t gibBytes(double gib, const char* what);

// ---- threads -----------------------------------------------------------------------------------

/// Locks `m`, waiting with the GIL released: the holder may run with the GIL released and need it
/// to poll its interrupter, so waiting with the GIL held could deadlock. Call with the GIL held.
std::unique_lock<std::mutex> lockReleasingGil(std::mutex& m);

// ---- the Python Asset object (asset.cpp) ------------------------------------------------------

/// Python threads may share an Asset while its methods run with the GIL released, so `mutex`
/// guards what its methods change: the metadata (stored centerline and slab tables) and the
/// cached slab sets. The grids are never changed after reading, so renderers read them unlocked.
struct PyAsset
{
    Asset asset;
    std::string path; ///< the file it was read from (empty when built in memory)
    mutable std::mutex mutex;
    std::shared_ptr<const SlabSets> slabs; ///< stored tables or built on demand, cached

    /// A copy of the asset (shared grids, copied metadata) for long work outside the lock (save,
    /// bench, the default view), taken with the GIL held (waiting for the lock with it released).
    Asset snapshot() const;
};
using AssetClass = py::class_<PyAsset, std::shared_ptr<PyAsset>>;

/// The asset's slab sets of `thickness` voxels (0: the stored ones, else the default): cached,
/// else the stored tables (when built for this lumen and of that thickness), else built now. The
/// GIL must be released; the sets stay valid while the caller holds the pointer.
std::shared_ptr<const SlabSets> assetSlabSets(PyAsset& pa, int thickness, Interrupter* interrupter);

// ---- per-stage binders -------------------------------------------------------------------------

void bindIo(py::module_& m);
void bindPhantom(py::module_& m);
void bindSegment(py::module_& m); // convert, convert_grid, convert_array
AssetClass bindAsset(py::module_& m);
void bindSlabs(py::module_& m, AssetClass& cls);
void bindCenterline(AssetClass& cls);
void bindRender(py::module_& m);
void bindSlabRenderer(py::module_& m);

} // namespace vdbslab::python
