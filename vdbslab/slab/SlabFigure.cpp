// Slab set figure (Li, Kaufman, Kreeger 2001, Fig. 5 and 6): boxes and portals over a slice.
#include <vdbslab/slab/SlabFigure.h>
#include <vdbslab/util/Error.h>

#include <algorithm>
#include <climits>

namespace vdbslab {

Image drawSlabFigure(const SlabSet& set, const openvdb::BoolGrid& lumen, const openvdb::FloatGrid* density,
                     const SlabFigureOptions& options)
{
    const int aw = set.axis, au = slabAxisU(aw), av = slabAxisV(aw);
    openvdb::CoordBBox bb = lumen.evalActiveVoxelBoundingBox();
    if (bb.empty()) bb = openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(15));
    const std::int32_t slice = options.slice == INT32_MIN ? (bb.min()[av] + bb.max()[av]) / 2 : options.slice;
    if (slice < bb.min()[av] || slice > bb.max()[av]) // a picture of nothing, silently
        throw InputError("slab figure", "slice " + std::to_string(slice) + " lies outside the lumen (" +
                                            std::to_string(bb.min()[av]) + " to " +
                                            std::to_string(bb.max()[av]) + " along the set's v axis)");
    const int margin = 4;
    const int u0 = bb.min()[au] - margin, w0 = bb.min()[aw] - margin;
    const int nu = bb.dim()[au] + 2 * margin, nw = bb.dim()[aw] + 2 * margin;
    const int s = options.pixelsPerVoxel > 0 ? options.pixelsPerVoxel : std::max(1, 768 / std::max(nu, nw));
    if (std::int64_t(nu) * s * std::int64_t(nw) * s > (std::int64_t(1) << 28))
        throw ResourceError("slab figure: image too large; lower pixelsPerVoxel");
    Image img(nu * s, nw * s);
    auto put = [&](int x, int y, float r, float g, float b) {
        if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
        float* p = img.pixel(x, y);
        p[0] = r, p[1] = g, p[2] = b, p[3] = 1.0f;
    };
    // Pixel (x, y) of voxel (u, w): x = (u - u0) * s .. , y from the top: w increases upwards.
    auto px = [&](double u) { return int(std::floor((u - u0) * s)); };
    auto py = [&](double w) { return int(std::floor((nw - (w - w0)) * s)) - 1; };

    auto lacc = lumen.getConstAccessor();
    std::unique_ptr<openvdb::FloatGrid::ConstAccessor> dacc;
    if (density) dacc = std::make_unique<openvdb::FloatGrid::ConstAccessor>(density->getConstAccessor());
    for (int w = w0; w < w0 + nw; ++w)
        for (int u = u0; u < u0 + nu; ++u) {
            openvdb::Coord c;
            c[au] = u, c[av] = slice, c[aw] = w;
            float g = 0.0f;
            if (dacc) g = std::clamp((dacc->getValue(c) + 1000.0f) / 1400.0f, 0.0f, 1.0f);
            const bool in = lacc.isValueOn(c);
            const float r = in ? 0.25f + 0.3f * g : g, gg = in ? 0.35f + 0.3f * g : g, b = in ? 0.8f : g;
            for (int y = 0; y < s; ++y)
                for (int x = 0; x < s; ++x) put((u - u0) * s + x, (nw - 1 - (w - w0)) * s + y, r, gg, b);
        }
    std::vector<std::uint8_t> lit(set.slabs.size(), 0);
    for (std::uint32_t h : options.highlight)
        if (h < lit.size()) lit[h] = 1;
    for (std::uint32_t i = 0; i < set.slabs.size(); ++i) {
        const openvdb::CoordBBox& b = set.slabs[i].box;
        if (slice < b.min()[av] || slice > b.max()[av]) continue;
        const int x0 = px(b.min()[au] - 0.5), x1 = px(b.max()[au] + 0.5) - 1;
        const int y0 = py(b.max()[aw] + 0.5) + 1, y1 = py(b.min()[aw] - 0.5);
        const float r = lit[i] ? 1.0f : 0.1f, g = lit[i] ? 0.9f : 0.9f, bl = lit[i] ? 0.1f : 0.2f;
        for (int x = x0; x <= x1; ++x) put(x, y0, r, g, bl), put(x, y1, r, g, bl);
        for (int y = y0; y <= y1; ++y) put(x0, y, r, g, bl), put(x1, y, r, g, bl);
    }
    for (const Portal& p : set.portals) {
        if (slice < p.v0 || slice > p.v1) continue;
        const int y = py(p.plane - 0.5);
        for (int x = px(p.u0 - 0.5); x < px(p.u1 + 0.5); ++x)
            for (int t = -1; t <= 1; ++t) put(x, y + t, 1.0f, 0.15f, 0.1f);
    }
    return img;
}

} // namespace vdbslab
