// GDCM only in this file (its headers break after OpenVDB's, see DicomSeriesReader.cpp).
#include "DicomSynth.h"

#include <gdcmAttribute.h>
#include <gdcmImageChangeTransferSyntax.h>
#include <gdcmImageWriter.h>
#include <gdcmMediaStorage.h>

#include <cstdint>
#include <stdexcept>
#include <vector>

namespace vdbslab::fuzz {

namespace {
template <std::uint16_t G, std::uint16_t E> void setString(gdcm::DataSet& ds, const char* value)
{
    gdcm::Attribute<G, E> a;
    a.SetValue(value);
    ds.Replace(a.GetAsDataElement());
}
} // namespace

void writeSyntheticSlice(const std::string& path, int index, DicomEncoding encoding)
{
    constexpr unsigned kSize = 16;
    gdcm::SmartPointer<gdcm::Image> image = new gdcm::Image;
    image->SetNumberOfDimensions(2);
    image->SetDimension(0, kSize);
    image->SetDimension(1, kSize);
    image->SetPixelFormat(gdcm::PixelFormat::INT16);
    image->SetPhotometricInterpretation(gdcm::PhotometricInterpretation::MONOCHROME2);
    image->SetSpacing(0, 0.75);
    image->SetSpacing(1, 0.75);
    image->SetSpacing(2, 1.0);
    const double origin[3] = {-6.0, -6.0, double(index)};
    image->SetOrigin(origin);
    const double cosines[6] = {1, 0, 0, 0, 1, 0};
    image->SetDirectionCosines(cosines);
    image->SetIntercept(-1024.0);
    image->SetSlope(1.0);

    // A lumen-like disc of air (stored 24 = -1000 HU) in soft tissue (stored 1064 = 40 HU).
    std::vector<std::int16_t> pixels(kSize * kSize);
    for (unsigned y = 0; y < kSize; ++y)
        for (unsigned x = 0; x < kSize; ++x) {
            const int dx = int(x) - 8, dy = int(y) - 8;
            pixels[y * kSize + x] = std::int16_t(dx * dx + dy * dy < 20 ? 24 : 1064 + int(x + y + index));
        }
    gdcm::DataElement pixelData(gdcm::Tag(0x7fe0, 0x0010));
    pixelData.SetByteValue(reinterpret_cast<const char*>(pixels.data()), std::uint32_t(pixels.size() * 2));
    image->SetDataElement(pixelData);

    gdcm::ImageWriter writer;
    if (encoding == DicomEncoding::Raw) {
        image->SetTransferSyntax(gdcm::TransferSyntax::ExplicitVRLittleEndian);
        writer.SetImage(*image);
    } else {
        image->SetTransferSyntax(gdcm::TransferSyntax::ExplicitVRLittleEndian);
        gdcm::ImageChangeTransferSyntax change;
        change.SetTransferSyntax(encoding == DicomEncoding::Jpeg2000 ? gdcm::TransferSyntax::JPEG2000Lossless
                                                                     : gdcm::TransferSyntax::RLELossless);
        change.SetInput(*image);
        if (!change.Change()) throw std::runtime_error("GDCM cannot encode " + path);
        writer.SetImage(change.GetOutput());
    }
    gdcm::DataSet& ds = writer.GetFile().GetDataSet();
    setString<0x0008, 0x0016>(ds, gdcm::MediaStorage::GetMSString(gdcm::MediaStorage::CTImageStorage));
    const std::string sop = "1.2.826.0.1.3680043.2.1125.42." + std::to_string(index + 1);
    gdcm::Attribute<0x0008, 0x0018> sopInstance;
    sopInstance.SetValue(sop.c_str());
    ds.Replace(sopInstance.GetAsDataElement());
    setString<0x0008, 0x0060>(ds, "CT");
    setString<0x0020, 0x000d>(ds, "1.2.826.0.1.3680043.2.1125.42.100");
    setString<0x0020, 0x000e>(ds, "1.2.826.0.1.3680043.2.1125.42.200");
    writer.SetFileName(path.c_str());
    if (!writer.Write()) throw std::runtime_error("GDCM cannot write " + path);
}

} // namespace vdbslab::fuzz
