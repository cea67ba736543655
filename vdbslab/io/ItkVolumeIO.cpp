// NIfTI-1/2 and NRRD through ITK's ImageIO classes (ITK 5); MetaImage is read by our own reader
// (MetaImageReader.h) and written through ITK.
//
// The ImageIO is chosen by extension rather than through ITK's factory registry, so nothing
// depends on which IO modules a host application happens to have registered. ITK works in LPS;
// we convert to RAS (negate x and y) at this boundary. NiftiImageIO applies scl_slope/scl_inter
// and picks sform or qform as NIfTI prescribes.
#include <vdbslab/io/VolumeIO.h>

#include <vdbslab/util/AtomicFile.h>

#include "io/FileChecks.h"
#include "io/MetaImageReader.h"
#include "io/PathText.h"

#include <itkImage.h>
#include <itkImageFileWriter.h>
#include <itkImageIOBase.h>
#include <itkMetaDataObject.h>
#include <itkMetaImageIO.h>
#include <itkNiftiImageIO.h>
#include <itkNrrdImageIO.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <future>
#include <limits>
#include <vector>

namespace vdbslab {

namespace {

using io_detail::hasExtension;

itk::ImageIOBase::Pointer ioFor(const std::string& path, std::string& formatName)
{
    if (hasExtension(path, ".nii") || hasExtension(path, ".nii.gz")) {
        formatName = "NIfTI";
        return itk::NiftiImageIO::New().GetPointer();
    }
    if (hasExtension(path, ".mhd") || hasExtension(path, ".mha")) {
        formatName = "MetaImage";
        return itk::MetaImageIO::New().GetPointer();
    }
    if (hasExtension(path, ".nrrd") || hasExtension(path, ".nhdr")) {
        formatName = "NRRD";
        return itk::NrrdImageIO::New().GetPointer();
    }
    return nullptr;
}

/// The read's peak bytes per voxel, its float array included. NiftiImageIO loads the file whole
/// into niftilib's buffer of the stored type, then copies it into ours (through a float buffer of
/// its own when scl_slope promotes integers to float); NrrdImageIO decodes into our buffer. A
/// stored type other than float is read into a buffer of that type, which is converted into the
/// floats allocated after the ImageIO (and niftilib's copy) is gone.
std::uint32_t readBytesPerVoxel(itk::ImageIOBase& io, const std::string& format)
{
    const std::uint32_t f = sizeof(float);
    const bool reportedFloat = io.GetComponentType() == itk::IOComponentEnum::FLOAT;
    const std::uint32_t reported = reportedFloat ? 0u : std::uint32_t(io.GetComponentSize());
    std::uint32_t library = 0; // the ImageIO's own copy while it reads
    if (format == "NIfTI") {
        library = std::uint32_t(io.GetComponentSize());
        std::string bitpix;
        if (itk::ExposeMetaData<std::string>(io.GetMetaDataDictionary(), "bitpix", bitpix))
            library = std::uint32_t(std::max(8L, std::strtol(bitpix.c_str(), nullptr, 10)) / 8);
        if (reportedFloat && library != f) library += f; // scl_slope's float buffer
    }
    return reportedFloat ? library + f : std::max(library + reported, reported + f);
}

/// Converts `count` voxels of the ImageIO's component type to float (as ImageFileReader would);
/// false for a type it does not know.
bool toFloat(const void* src, itk::IOComponentEnum type, std::size_t count, float* dst)
{
    auto cast = [&](auto tag) {
        using T = decltype(tag);
        const T* s = static_cast<const T*>(src);
        for (std::size_t o = 0; o < count; ++o) dst[o] = static_cast<float>(s[o]);
        return true;
    };
    using C = itk::IOComponentEnum;
    switch (type) {
    case C::UCHAR:
        return cast((unsigned char)0);
    case C::CHAR:
        return cast((signed char)0);
    case C::USHORT:
        return cast((unsigned short)0);
    case C::SHORT:
        return cast(short(0));
    case C::UINT:
        return cast(0u);
    case C::INT:
        return cast(0);
    case C::ULONG:
        return cast(0ul);
    case C::LONG:
        return cast(0l);
    case C::ULONGLONG:
        return cast(0ull);
    case C::LONGLONG:
        return cast(0ll);
    case C::DOUBLE:
        return cast(0.0);
    default:
        return false;
    }
}

std::string describe(const itk::ExceptionObject& e)
{
    std::string d = e.GetDescription();
    d.erase(std::remove(d.begin(), d.end(), '\n'), d.end());
    return d;
}

} // namespace

CtVolume readImageFile(const std::string& path, const ReadOptions& options)
{
    // MetaImage goes to our own reader, not ITK's MetaIO (see MetaImageReader.h).
    if (hasExtension(path, ".mha") || hasExtension(path, ".mhd")) return readMetaImage(path, options);
    std::string format;
    itk::ImageIOBase::Pointer io = ioFor(path, format);
    if (!io) throw InputError(path, "unsupported file type");
    io->SetFileName(path);
    if (format == "NIfTI") checkNiftiHeaderNumbers(path);
    if (format == "NRRD") checkNrrdData(path);
    if (!io->CanReadFile(path.c_str()))
        throw InputError(path, "not a readable " + format + " file (bad header or magic)");
    try {
        io->ReadImageInformation();
    } catch (const itk::ExceptionObject& e) {
        throw InputError(path, "bad " + format + " header: " + describe(e));
    }
    const unsigned nd = io->GetNumberOfDimensions();
    if (nd < 2 || nd > 4)
        throw InputError(path, "expected a 3-D image, found " + std::to_string(nd) + " dimensions");
    if (nd == 4 && io->GetDimensions(3) > 1)
        throw InputError(path, "4-D image with " + std::to_string(io->GetDimensions(3)) +
                                   " time points; expected one volume");
    if (io->GetNumberOfComponents() != 1)
        throw InputError(path, "expected a scalar image, found " +
                                   std::to_string(io->GetNumberOfComponents()) + " components per voxel");

    std::uint64_t dims[3] = {1, 1, 1};
    double spacing[3] = {1, 1, 1}, origin[3] = {0, 0, 0};
    double dir[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    for (unsigned a = 0; a < std::min(nd, 3u); ++a) {
        dims[a] = io->GetDimensions(a);
        spacing[a] = io->GetSpacing(a);
        origin[a] = io->GetOrigin(a);
        const std::vector<double> d = io->GetDirection(a);
        for (unsigned c = 0; c < std::min<std::size_t>(3, d.size()); ++c) dir[a][c] = d[c];
    }
    const std::uint64_t voxels = dims[0] * dims[1] * dims[2];
    for (unsigned a = 0; a < 3; ++a)
        if (dims[a] == 0 || dims[a] > (1u << 20)) throw InputError(path, "invalid image size in header");
    if (voxels > (std::uint64_t(1) << 31))
        throw InputError(path, "header claims " + std::to_string(voxels) +
                                   " voxels (over 2^31): refusing an absurd size");
    for (unsigned a = 0; a < 3; ++a)
        if (!std::isfinite(spacing[a]) || !(spacing[a] > 0.0))
            throw InputError(path, "invalid voxel spacing " + std::to_string(spacing[a]) + " mm along axis " +
                                       std::to_string(a));

    // GetImageSizeInBytes throws through a noexcept path on an unknown voxel type (the process
    // terminates; fuzz_meta_nrrd found it), so the type is checked first.
    const itk::IOComponentEnum type = io->GetComponentType();
    if (type == itk::IOComponentEnum::UNKNOWNCOMPONENTTYPE ||
        (type != itk::IOComponentEnum::FLOAT && !toFloat(nullptr, type, 0, nullptr))) // long double
        throw InputError(path, "unknown or unsupported voxel type in the " + format + " header");
    checkMemoryBudget(voxels, options, path, readBytesPerVoxel(*io, format));
    const std::uint64_t dataBytes = io->GetImageSizeInBytes();
    // The gzip check decompresses the whole file once more; it runs beside ITK's own read, so on
    // two or more cores it costs no wall time. Its verdict is taken before the voxels are used (a
    // std::async future also waits in its destructor, so nothing outlives this function).
    std::future<void> gzipCheck;
    if (hasExtension(path, ".gz"))
        gzipCheck = std::async(std::launch::async, [path, dataBytes] { checkGzipComplete(path, dataBytes); });
    checkInterrupt(options.interrupter, 20);

    // The ImageIO reads straight into our float array, or into one buffer of the stored type that
    // is converted afterwards: ImageFileReader would add an image of its own and a copy (the read
    // of an int16 .nii.gz peaked at 10 bytes a voxel; now 6).
    CtVolume v;
    v.source = path;
    v.dims = openvdb::Coord(int(dims[0]), int(dims[1]), int(dims[2]));
    itk::ImageIORegion region(nd);
    for (unsigned a = 0; a < nd; ++a) {
        region.SetIndex(a, 0);
        region.SetSize(a, io->GetDimensions(a));
    }
    io->SetIORegion(region);
    const bool stagedRead = type != itk::IOComponentEnum::FLOAT;
    std::vector<unsigned char> stored;
    try {
        if (stagedRead)
            stored.resize(dataBytes);
        else
            v.hu.resize(voxels);
        io->Read(stagedRead ? static_cast<void*>(stored.data()) : static_cast<void*>(v.hu.data()));
        io = nullptr; // NiftiImageIO keeps its copy of the file until it is destroyed
        if (gzipCheck.valid()) gzipCheck.get(); // rethrows InputError for truncated data
        checkInterrupt(options.interrupter, 80);
        if (stagedRead) {
            v.hu.resize(voxels);
            toFloat(stored.data(), type, v.hu.size(), v.hu.data());
        }
    } catch (const itk::ExceptionObject& e) {
        throw InputError(path,
                         "cannot read " + format + " voxel data (truncated or corrupt?): " + describe(e));
    } catch (const std::bad_alloc&) {
        throw ResourceError(path + ": out of memory reading voxel data");
    }
    // LPS -> RAS: negate x and y of the origin and of each axis direction.
    const openvdb::Vec3d o(-origin[0], -origin[1], origin[2]);
    openvdb::Vec3d axes[3];
    // GetDirection(a) is axis a's unit direction (column a of ITK's direction matrix).
    for (int a = 0; a < 3; ++a) axes[a] = openvdb::Vec3d(-dir[a][0], -dir[a][1], dir[a][2]);
    v.indexToWorld =
        makeIndexToWorld(openvdb::Vec3d(spacing[0], spacing[1], spacing[2]), o, axes[0], axes[1], axes[2]);
    validateVolume(v, path);
    return v;
}

void writeVolume(const CtVolume& volume, const std::string& path, bool asFloat, Interrupter* interrupter)
{
    std::string format;
    itk::ImageIOBase::Pointer io = ioFor(path, format);
    // .mhd keeps its voxels in a second file named after the header, which an atomic rename of
    // the header alone would orphan; .mha is the single-file MetaImage.
    if (!io || hasExtension(path, ".mhd") || hasExtension(path, ".nhdr"))
        throw OutputError(path, "unsupported output type (use .nii, .nii.gz, .mha or .nrrd)");
    validateVolume(volume, "volume for " + path);
    checkInterrupt(interrupter, 0);

    auto fill = [&](auto image) {
        using ImageT = typename decltype(image)::ObjectType;
        using Pixel = typename ImageT::PixelType;
        typename ImageT::RegionType region;
        typename ImageT::SizeType size = {
            {std::size_t(volume.dims.x()), std::size_t(volume.dims.y()), std::size_t(volume.dims.z())}};
        region.SetSize(size);
        image->SetRegions(region);
        image->Allocate();
        const openvdb::Vec3d sp = volume.spacing();
        typename ImageT::SpacingType spacing;
        typename ImageT::PointType origin;
        typename ImageT::DirectionType direction;
        for (int a = 0; a < 3; ++a) {
            spacing[a] = sp[a];
            const openvdb::Vec3d axis = volume.indexToWorld.row(a).getVec3() / sp[a];
            direction[0][a] = -axis[0]; // RAS -> LPS
            direction[1][a] = -axis[1];
            direction[2][a] = axis[2];
        }
        origin[0] = -volume.indexToWorld(3, 0);
        origin[1] = -volume.indexToWorld(3, 1);
        origin[2] = volume.indexToWorld(3, 2);
        image->SetSpacing(spacing);
        image->SetOrigin(origin);
        image->SetDirection(direction);
        Pixel* dst = image->GetBufferPointer();
        for (std::size_t o = 0; o < volume.hu.size(); ++o) {
            const float v = volume.hu[o];
            if constexpr (std::is_same_v<Pixel, float>)
                dst[o] = v;
            else
                dst[o] = Pixel(std::clamp(std::lround(v), long(std::numeric_limits<Pixel>::min()),
                                          long(std::numeric_limits<Pixel>::max())));
        }
        writeAtomically(path, [&](const std::string& temp) {
            auto writer = itk::ImageFileWriter<ImageT>::New();
            writer->SetFileName(temp);
            writer->SetImageIO(io);
            writer->SetInput(image);
            writer->SetUseCompression(true);
            try {
                writer->Update();
            } catch (const itk::ExceptionObject& e) {
                throw OutputError(path, describe(e));
            }
            // ITK's writer cannot be stopped part way; an interrupt during it still leaves no
            // file (the temporary one is removed).
            checkInterrupt(interrupter, 100);
        });
    };
    if (asFloat)
        fill(itk::Image<float, 3>::New());
    else
        fill(itk::Image<short, 3>::New());
}

} // namespace vdbslab
