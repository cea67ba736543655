// vdbslab Python module: PYBIND11_MODULE and the helpers every binding file shares.
//
// The bindings mirror the library's tree: errors.cpp (util/Error.h), io.cpp (io/VolumeIO.h),
// phantom.cpp, segment.cpp (convert: io -> segment -> asset), asset.cpp, slab.cpp, centerline.cpp,
// render.cpp. Arrays are (z, y, x) = (k, j, i): numpy's C order of the library's i-fastest storage.
#include "common.h"

#include <vdbslab/Version.h>

#include <openvdb/openvdb.h>

#include <cmath>

namespace vdbslab::python {

// ---- PyInterrupter -----------------------------------------------------------------------------

PyInterrupter::PyInterrupter(py::object progress)
    : mProgress(std::move(progress)), mOwner(std::this_thread::get_id()),
      mLastPoll(std::chrono::steady_clock::now())
{
    if (!mProgress.is_none() && !PyCallable_Check(mProgress.ptr()))
        throw py::type_error("progress must be callable(stage, percent) or None");
}

PyInterrupter::~PyInterrupter()
{
    Py_XDECREF(mType);
    Py_XDECREF(mValue);
    Py_XDECREF(mTrace);
}

void PyInterrupter::stage(const char* name)
{
    mStage = name;
    mLastPercent = -2;
    if (poll(0, true)) throw InterruptedError();
}

void PyInterrupter::done()
{
    if (poll(100, true)) throw InterruptedError();
}

bool PyInterrupter::wasInterrupted(int percent)
{
    if (mStop.load(std::memory_order_relaxed)) return true;
    if (std::this_thread::get_id() != mOwner) return false;
    return poll(percent, false);
}

bool PyInterrupter::poll(int percent, bool force)
{
    if (mStop.load(std::memory_order_relaxed)) return true;
    const bool report = mProgress && !mProgress.is_none() && percent >= 0 && percent != mLastPercent;
    const auto now = std::chrono::steady_clock::now();
    // Signals are checked at most every 20 ms: reacquiring the GIL is not free.
    if (!force && !report && now - mLastPoll < std::chrono::milliseconds(20)) return false;
    mLastPoll = now;
    py::gil_scoped_acquire gil;
    try {
        if (report) {
            mLastPercent = percent;
            mProgress(mStage, percent);
        }
        if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    } catch (py::error_already_set& e) {
        e.restore();
        PyErr_Fetch(&mType, &mValue, &mTrace);
        mStop = true;
    } catch (const std::exception& e) {
        PyErr_SetString(PyExc_RuntimeError, e.what());
        PyErr_Fetch(&mType, &mValue, &mTrace);
        mStop = true;
    }
    return mStop.load();
}

void PyInterrupter::raise()
{
    if (mType) {
        PyErr_Restore(mType, mValue, mTrace);
        mType = mValue = mTrace = nullptr;
    } else {
        PyErr_SetNone(PyExc_KeyboardInterrupt);
    }
    throw py::error_already_set();
}

// ---- numpy and conversions ---------------------------------------------------------------------

py::array_t<float> adoptHu(CtVolume&& volume)
{
    const openvdb::Coord d = volume.dims;
    return adoptVector(std::move(volume.hu), {d.z(), d.y(), d.x()});
}

CtVolume volumeFromArray(const py::array& hu, const openvdb::math::Mat4d& indexToWorld,
                         const std::string& source)
{
    const auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(hu);
    if (!a || a.ndim() != 3) throw py::value_error("hu must be a 3D array indexed [z, y, x]");
    CtVolume v;
    v.dims = openvdb::Coord(int(a.shape(2)), int(a.shape(1)), int(a.shape(0)));
    v.hu.assign(a.data(), a.data() + a.size());
    v.indexToWorld = indexToWorld;
    v.source = source;
    validateVolume(v, source);
    return v;
}

openvdb::math::Mat4d indexToWorldFrom(const py::object& indexToWorld, const py::object& spacing,
                                      const py::object& origin)
{
    if (!indexToWorld.is_none()) {
        const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(indexToWorld);
        if (!a || a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
            throw py::value_error("index_to_world must be a 4x4 matrix (OpenVDB row-vector convention)");
        openvdb::math::Mat4d m;
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) m(r, c) = a.at(r, c);
        return m;
    }
    const openvdb::Vec3d sp = spacing.is_none() ? openvdb::Vec3d(1.0) : toVec3(spacing, "spacing");
    const openvdb::Vec3d o = origin.is_none() ? openvdb::Vec3d(0.0) : toVec3(origin, "origin");
    return makeIndexToWorld(sp, o);
}

openvdb::Vec3d toVec3(const py::handle& value, const char* what)
{
    try {
        const auto v = value.cast<std::vector<double>>();
        if (v.size() == 3) return openvdb::Vec3d(v[0], v[1], v[2]);
    } catch (const py::cast_error&) {
    }
    throw py::value_error(std::string(what) + ": expected three numbers (x, y, z)");
}

py::tuple fromVec3(const openvdb::Vec3d& v)
{
    return py::make_tuple(v.x(), v.y(), v.z());
}

py::tuple fromCoord(const openvdb::Coord& c)
{
    return py::make_tuple(c.x(), c.y(), c.z());
}

py::tuple fromBBox(const openvdb::CoordBBox& b)
{
    return py::make_tuple(fromCoord(b.min()), fromCoord(b.max()));
}

py::list fromMat4(const openvdb::math::Mat4d& m)
{
    py::list rows;
    for (int r = 0; r < 4; ++r) rows.append(py::make_tuple(m(r, 0), m(r, 1), m(r, 2), m(r, 3)));
    return rows;
}

py::object fromJson(const std::string& text)
{
    return py::module_::import("json").attr("loads")(text);
}

py::dict fromSegment(const SegmentInfo& s)
{
    py::dict d;
    d["id"] = s.id;
    d["role"] = roleName(s.role);
    d["voxels"] = s.voxels;
    d["volume_ml"] = s.volumeMl;
    d["bbox"] = fromBBox(s.bbox);
    d["max_radius_mm"] = s.maxRadiusMm;
    d["elongation"] = s.elongation;
    return d;
}

py::dict volumeDict(CtVolume&& volume)
{
    py::dict d;
    d["dims"] = fromCoord(volume.dims);
    d["spacing_mm"] = fromVec3(volume.spacing());
    d["index_to_world"] = fromMat4(volume.indexToWorld);
    d["source"] = volume.source;
    d["hu"] = adoptHu(std::move(volume));
    return d;
}

int toAxis(const py::handle& axis)
{
    if (py::isinstance<py::str>(axis)) {
        const std::string s = axis.cast<std::string>();
        if (s == "x" || s == "X") return 0;
        if (s == "y" || s == "Y") return 1;
        if (s == "z" || s == "Z") return 2;
    } else if (py::isinstance<py::int_>(axis)) {
        const int a = axis.cast<int>();
        if (a >= 0 && a <= 2) return a;
    }
    throw py::value_error("axis must be 0, 1, 2 or 'x', 'y', 'z'");
}

std::string pathText(const py::handle& path)
{
    return py::module_::import("os").attr("fsdecode")(path).cast<std::string>();
}

TransferFunction transferFunctionArg(const py::object& preset)
{
    if (py::isinstance<py::str>(preset) || py::isinstance<py::bytes>(preset) ||
        py::hasattr(preset, "__fspath__"))
        return loadTransferFunction(pathText(preset));
    py::object spec = preset;
    if (!py::isinstance<py::dict>(preset)) { // the points alone
        py::dict d;
        d["points"] = preset;
        spec = d;
    }
    std::string text;
    try {
        text = py::module_::import("json").attr("dumps")(spec).cast<std::string>();
    } catch (const py::error_already_set&) {
        throw py::type_error("preset must be a preset name, a .json path, or [[HU, r, g, b, opacity], ...]");
    }
    return transferFunctionFromJson(text, "preset");
}

std::uint64_t gibBytes(double gib, const char* what)
{
    if (!(gib > 0.0 && gib <= double(1 << 30)))
        throw py::value_error(std::string(what) + " must be in (0, 2^30] GiB");
    return std::uint64_t(gib * double(1 << 30));
}

std::unique_lock<std::mutex> lockReleasingGil(std::mutex& m)
{
    std::unique_lock<std::mutex> lock(m, std::try_to_lock);
    if (!lock.owns_lock()) {
        py::gil_scoped_release nogil;
        lock.lock();
    }
    return lock;
}

Asset PyAsset::snapshot() const
{
    const std::unique_lock<std::mutex> lock = lockReleasingGil(mutex);
    return asset;
}

} // namespace vdbslab::python

PYBIND11_MODULE(vdbslab, m)
{
    using namespace vdbslab::python;
    openvdb::initialize();
    m.doc() = "vdbslab: CT volumes -> sparse OpenVDB colon assets, and their rendering "
              "(virtual colonoscopy). Arrays are indexed [z, y, x]; world coordinates are RAS mm.";
    m.attr("__version__") = vdbslab::version();
    m.def("version", &vdbslab::version, "The library's version.");
    bindErrors(m);
    bindIo(m);
    bindPhantom(m);
    bindSegment(m);
    AssetClass asset = bindAsset(m);
    bindSlabs(m, asset);
    bindCenterline(asset);
    bindRender(m);
    bindSlabRenderer(m);
}
