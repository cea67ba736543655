// DICOM CT series through GDCM (PS3.3 C.7.6.2 Image Plane module for the geometry).
//
// Slices are ordered by ImagePositionPatient projected on the slice normal (row x column
// direction cosines), never by file name or InstanceNumber; spacing between slices comes from the
// measured positions, in-plane spacing from PixelSpacing. GDCM decodes the compressed transfer
// syntaxes (JPEG 2000, JPEG-LS, RLE, JPEG). This file includes GDCM only: its headers break when
// included after OpenVDB's (bswap_32), so vdbslab types are reached through VolumeIO.h only
// after the GDCM headers.
#include <gdcmAttribute.h>
#include <gdcmDataSet.h>
#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmReader.h>
#include <gdcmTag.h>

#include <vdbslab/io/VolumeIO.h>

#include "io/DicomStructureCheck.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <map>
#include <new>
#include <optional>
#include <set>
#include <sstream>
#include <vector>

namespace fs = std::filesystem;

namespace vdbslab {

namespace {

struct SliceHeader
{
    std::string file;
    std::string seriesUid;
    std::string seriesDescription;
    /// Why this file cannot be a slice (bad geometry or rescale); raised only if its series is read.
    std::exception_ptr problem;
    std::array<double, 3> position{}; // LPS mm
    std::array<double, 6> orientation{};
    std::array<double, 2> pixelSpacing{}; // row spacing (between rows), column spacing
    unsigned rows = 0, columns = 0, frames = 1;
    double slope = 1.0, intercept = 0.0;
    double along = 0.0; // position on the slice normal
};

std::string stringValue(const gdcm::DataSet& ds, const gdcm::Tag& tag)
{
    if (!ds.FindDataElement(tag)) return {};
    const gdcm::DataElement& de = ds.GetDataElement(tag);
    const gdcm::ByteValue* bv = de.GetByteValue();
    if (!bv) return {};
    std::string s(bv->GetPointer(), bv->GetLength());
    while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
    return s;
}

/// Parses a backslash-separated decimal string (DS) with exactly `n` values.
bool parseDS(const std::string& text, double* out, int n)
{
    std::istringstream s(text);
    std::string item;
    int i = 0;
    while (std::getline(s, item, '\\')) {
        if (i >= n) return false;
        try {
            std::size_t used = 0;
            out[i] = std::stod(item, &used);
        } catch (...) {
            return false;
        }
        if (!std::isfinite(out[i])) return false;
        ++i;
    }
    return i == n;
}

/// Parses the slice geometry and rescale of a header whose series is known.
void parseSlice(const std::string& file, const gdcm::DataSet& ds, SliceHeader& h);

/// Reads the header of `file`; false when it is not DICOM at all, or not an image with a place in
/// space (a dose report, a presentation state, a key object note of the same study): skipped
/// quietly, as a study folder holds them beside its series.
bool readHeader(const std::string& file, SliceHeader& h)
{
    const std::optional<std::vector<unsigned char>> bytes = readIfDicom(file);
    if (!bytes) return false;
    checkDicomStructure(file, *bytes);
    gdcm::Reader reader;
    reader.SetFileName(file.c_str());
    std::set<gdcm::Tag> tags = {
        gdcm::Tag(0x0020, 0x000e), gdcm::Tag(0x0020, 0x0032), gdcm::Tag(0x0020, 0x0037),
        gdcm::Tag(0x0028, 0x0030), gdcm::Tag(0x0028, 0x0010), gdcm::Tag(0x0028, 0x0011),
        gdcm::Tag(0x0028, 0x0008), gdcm::Tag(0x0028, 0x1052), gdcm::Tag(0x0028, 0x1053),
        gdcm::Tag(0x0008, 0x0060), gdcm::Tag(0x0008, 0x103e)};
    if (!reader.ReadSelectedTags(tags)) return false;
    const gdcm::DataSet& ds = reader.GetFile().GetDataSet();
    h.file = file;
    h.seriesUid = stringValue(ds, gdcm::Tag(0x0020, 0x000e));
    h.seriesDescription = stringValue(ds, gdcm::Tag(0x0008, 0x103e));
    if (!ds.FindDataElement(gdcm::Tag(0x0020, 0x0032)) && !ds.FindDataElement(gdcm::Tag(0x0020, 0x0037)) &&
        !ds.FindDataElement(gdcm::Tag(0x0028, 0x0030)))
        return false; // no place in space: not a slice
    try {
        parseSlice(file, ds, h);
    } catch (const InputError&) {
        h.problem = std::current_exception();
    }
    return true;
}

void parseSlice(const std::string& file, const gdcm::DataSet& ds, SliceHeader& h)
{
    const std::string ipp = stringValue(ds, gdcm::Tag(0x0020, 0x0032));
    const std::string iop = stringValue(ds, gdcm::Tag(0x0020, 0x0037));
    const std::string ps = stringValue(ds, gdcm::Tag(0x0028, 0x0030));
    if (!parseDS(ipp, h.position.data(), 3))
        throw InputError(file, "missing or invalid ImagePositionPatient");
    if (!parseDS(iop, h.orientation.data(), 6))
        throw InputError(file, "missing or invalid ImageOrientationPatient");
    if (!parseDS(ps, h.pixelSpacing.data(), 2)) throw InputError(file, "missing or invalid PixelSpacing");
    auto us = [&](const gdcm::Tag& t) -> unsigned {
        if (!ds.FindDataElement(t)) return 0;
        const gdcm::ByteValue* bv = ds.GetDataElement(t).GetByteValue();
        if (!bv || bv->GetLength() < 2) return 0;
        std::uint16_t v;
        std::memcpy(&v, bv->GetPointer(), 2); // explicit/implicit little endian (GDCM swaps big endian)
        return v;
    };
    h.rows = us(gdcm::Tag(0x0028, 0x0010));
    h.columns = us(gdcm::Tag(0x0028, 0x0011));
    const std::string frames = stringValue(ds, gdcm::Tag(0x0028, 0x0008));
    if (!frames.empty()) h.frames = unsigned(std::atoi(frames.c_str()));
    const std::string slope = stringValue(ds, gdcm::Tag(0x0028, 0x1053));
    const std::string intercept = stringValue(ds, gdcm::Tag(0x0028, 0x1052));
    if (!slope.empty() && !parseDS(slope, &h.slope, 1)) throw InputError(file, "invalid RescaleSlope");
    if (!intercept.empty() && !parseDS(intercept, &h.intercept, 1))
        throw InputError(file, "invalid RescaleIntercept");
}

/// "UID" (N slices, RxC, "description") for each series of `slices`, in UID order.
std::string describeSeries(const std::vector<SliceHeader>& slices)
{
    struct Summary
    {
        int count = 0;
        const SliceHeader* first = nullptr;
    };
    std::map<std::string, Summary> series;
    for (const SliceHeader& s : slices) {
        Summary& m = series[s.seriesUid];
        if (!m.first) m.first = &s;
        ++m.count;
    }
    std::ostringstream out;
    const char* separator = "";
    for (const auto& [uid, m] : series) {
        out << separator << (uid.empty() ? "(no SeriesInstanceUID)" : uid) << " (" << m.count
            << (m.count == 1 ? " slice" : " slices");
        if (m.first->columns && m.first->rows) out << ", " << m.first->columns << "x" << m.first->rows;
        if (!m.first->seriesDescription.empty())
            out << ", \"" << m.first->seriesDescription.substr(0, 64) << "\"";
        out << ")";
        separator = "; ";
    }
    return out.str();
}

std::size_t countSeries(const std::vector<SliceHeader>& slices)
{
    std::set<std::string> uids;
    for (const SliceHeader& s : slices) uids.insert(s.seriesUid);
    return uids.size();
}

std::array<double, 3> cross(const double* a, const double* b)
{
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}

/// Decodes one slice's stored values into HU.
void decodeSlice(const SliceHeader& h, float* out)
{
    gdcm::ImageReader reader;
    reader.SetFileName(h.file.c_str());
    if (!reader.Read())
        throw InputError(h.file, "cannot read DICOM image (corrupt file or unsupported encoding)");
    const gdcm::Image& image = reader.GetImage();
    const gdcm::PixelFormat pf = image.GetPixelFormat();
    if (pf.GetSamplesPerPixel() != 1) throw InputError(h.file, "not a grayscale image");
    const std::size_t n = std::size_t(h.rows) * h.columns;
    const std::size_t bytes = image.GetBufferLength();
    const unsigned bpp = pf.GetBitsAllocated() / 8;
    if (bpp != 1 && bpp != 2 && bpp != 4)
        throw InputError(h.file, "unsupported BitsAllocated " + std::to_string(pf.GetBitsAllocated()));
    if (bytes != n * bpp) throw InputError(h.file, "pixel data size does not match Rows x Columns");
    std::vector<char> buffer(bytes);
    if (!image.GetBuffer(buffer.data()))
        throw InputError(h.file, "cannot decode pixel data (corrupt compressed frame?)");
    const bool isSigned = pf.GetPixelRepresentation() == 1;
    for (std::size_t p = 0; p < n; ++p) {
        double v;
        const char* q = buffer.data() + p * bpp;
        if (bpp == 1)
            v = isSigned ? double(*reinterpret_cast<const std::int8_t*>(q)) : double(std::uint8_t(*q));
        else if (bpp == 2) {
            std::uint16_t u;
            std::memcpy(&u, q, 2);
            v = isSigned ? double(std::int16_t(u)) : double(u);
        } else {
            std::uint32_t u;
            std::memcpy(&u, q, 4);
            v = isSigned ? double(std::int32_t(u)) : double(u);
        }
        out[p] = float(v * h.slope + h.intercept);
    }
}

} // namespace

CtVolume readDicomSeries(const std::string& directory, const ReadOptions& options)
{
    std::vector<std::string> files;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(directory, ec))
        if (entry.is_regular_file(ec)) files.push_back(entry.path().string());
    if (ec) throw InputError(directory, "cannot list folder: " + ec.message());
    std::sort(files.begin(), files.end()); // for deterministic messages only; order comes from positions
    if (files.empty()) throw InputError(directory, "folder is empty (expected a DICOM series)");

    std::vector<SliceHeader> slices;
    for (const std::string& f : files) {
        SliceHeader h;
        try {
            if (readHeader(f, h)) slices.push_back(h);
        } catch (const std::bad_alloc&) { // GDCM allocating what a corrupt length field declares
            throw InputError(f, "corrupt DICOM: a declared size exceeds the available memory");
        }
    }
    if (slices.empty())
        throw InputError(directory, "no DICOM images among " + std::to_string(files.size()) + " files");

    // One series (the one asked for, or the folder's only one), one size, one orientation. A study
    // folder (a colonography's supine and prone scans, a scout) holds several.
    const std::size_t seriesCount = countSeries(slices);
    if (!options.dicomSeries.empty()) {
        std::vector<SliceHeader> chosen;
        for (SliceHeader& s : slices)
            if (s.seriesUid.rfind(options.dicomSeries, 0) == 0) chosen.push_back(std::move(s));
        if (chosen.empty())
            throw InputError(directory, "no series whose SeriesInstanceUID starts with " +
                                            options.dicomSeries + "; the folder holds " +
                                            describeSeries(slices));
        if (countSeries(chosen) > 1)
            throw InputError(directory, "series " + options.dicomSeries + " is the start of " +
                                            std::to_string(countSeries(chosen)) + " SeriesInstanceUIDs: " +
                                            describeSeries(chosen) + "; give more of the UID");
        slices = std::move(chosen);
    } else if (seriesCount > 1) {
        throw InputError(directory, "folder holds " + std::to_string(seriesCount) +
                                        " series: " + describeSeries(slices) +
                                        "; choose one with --series UID (a unique start of it is enough)");
    }
    for (const SliceHeader& s : slices)
        if (s.problem) std::rethrow_exception(s.problem);
    const SliceHeader& first = slices.front();
    for (const auto& s : slices) {
        if (s.frames != 1)
            throw InputError(s.file, "multi-frame images are not supported in a series folder");
        if (s.rows != first.rows || s.columns != first.columns)
            throw InputError(directory, "slices of different sizes (" + std::to_string(first.columns) + "x" +
                                            std::to_string(first.rows) + " and " + std::to_string(s.columns) +
                                            "x" + std::to_string(s.rows) + " in " + s.file + ")");
        for (int c = 0; c < 6; ++c)
            if (std::abs(s.orientation[c] - first.orientation[c]) > 1e-4)
                throw InputError(directory, "slices with different ImageOrientationPatient (" + s.file + ")");
        if (!(s.pixelSpacing[0] > 0 && s.pixelSpacing[1] > 0) ||
            std::abs(s.pixelSpacing[0] - first.pixelSpacing[0]) > 1e-6 ||
            std::abs(s.pixelSpacing[1] - first.pixelSpacing[1]) > 1e-6)
            throw InputError(s.file, "invalid or differing PixelSpacing");
    }
    if (first.rows == 0 || first.columns == 0) throw InputError(first.file, "image has no Rows/Columns");

    const double* rowDir = first.orientation.data();     // direction of increasing column index
    const double* colDir = first.orientation.data() + 3; // direction of increasing row index
    const std::array<double, 3> normal = cross(rowDir, colDir);
    const double nlen = std::sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
    if (!(nlen > 0.5)) throw InputError(first.file, "degenerate ImageOrientationPatient");
    for (auto& s : slices)
        s.along = (s.position[0] * normal[0] + s.position[1] * normal[1] + s.position[2] * normal[2]) / nlen;
    std::sort(slices.begin(), slices.end(),
              [](const SliceHeader& a, const SliceHeader& b) { return a.along < b.along; });

    const std::size_t nz = slices.size();
    double step = 1.0;
    if (nz > 1) {
        std::vector<double> gaps;
        for (std::size_t k = 1; k < nz; ++k) gaps.push_back(slices[k].along - slices[k - 1].along);
        std::vector<double> sorted = gaps;
        std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
        const double median = sorted[sorted.size() / 2];
        for (std::size_t k = 0; k < gaps.size(); ++k) {
            if (gaps[k] < 1e-3)
                throw InputError(directory, "two slices at the same position (" + slices[k].file + ", " +
                                                slices[k + 1].file + ")");
            if (std::abs(gaps[k] - median) > options.sliceGapTolerance * median + 1e-3) {
                std::ostringstream s;
                s << "non-uniform slice spacing: " << gaps[k] << " mm between " << slices[k].file << " and "
                  << slices[k + 1].file << " where the series steps " << median << " mm (missing slice?)";
                throw InputError(directory, s.str());
            }
        }
        step = (slices.back().along - slices.front().along) / double(nz - 1);
    }

    const std::uint64_t voxels = std::uint64_t(first.columns) * first.rows * nz;
    checkMemoryBudget(voxels, options, directory);
    CtVolume v;
    v.source = directory;
    v.dims = openvdb::Coord(int(first.columns), int(first.rows), int(nz));
    v.hu.resize(voxels);
    for (std::size_t k = 0; k < nz; ++k) {
        checkInterrupt(options.interrupter, int(100 * k / nz));
        try {
            decodeSlice(slices[k], v.hu.data() + std::size_t(first.columns) * first.rows * k);
        } catch (const std::bad_alloc&) {
            throw InputError(slices[k].file, "corrupt DICOM: a declared size exceeds the available memory");
        }
    }

    // Index -> world. k follows the measured slice positions (handles gantry tilt), expressed as
    // the mean step between the first and last slice.
    openvdb::Vec3d kAxis(normal[0] / nlen, normal[1] / nlen, normal[2] / nlen);
    if (nz > 1) {
        const auto& a = slices.front().position;
        const auto& b = slices.back().position;
        kAxis = openvdb::Vec3d(b[0] - a[0], b[1] - a[1], b[2] - a[2]) / double(nz - 1);
        step = kAxis.length();
        kAxis /= step;
    }
    auto ras = [](double x, double y, double z) { return openvdb::Vec3d(-x, -y, z); };
    const openvdb::Vec3d origin =
        ras(slices.front().position[0], slices.front().position[1], slices.front().position[2]);
    v.indexToWorld =
        makeIndexToWorld(openvdb::Vec3d(first.pixelSpacing[1], first.pixelSpacing[0], step), origin,
                         ras(rowDir[0], rowDir[1], rowDir[2]), ras(colDir[0], colDir[1], colDir[2]),
                         ras(kAxis[0], kAxis[1], kAxis[2]));
    validateVolume(v, directory);
    return v;
}

} // namespace vdbslab
