// Embedding vdbslab: a program that makes its own OpenVDB grid in code (no file, no conversion)
// and renders it in memory with vdbslab's exact reference ray caster and, with EMBEDDING_WITH_GL,
// with the slab renderer both in memory and into the program's own OpenGL framebuffer (its own
// headless EGL context, as a host application's GL view would be). The grid is what a colon
// asset's density grid looks like (docs/asset-format.md): HU, a hollow tube of air (-1000 HU)
// inside a +40 HU tissue wall, 0.7 mm voxels, background 0 HU outside the wall.
//
// Prints one line and exits 0 when the 128x128 frame is non-empty and NaN-free, 1 otherwise.
// Built against the installed package by the CTest test `embedding_package` (docs/embedding.md).
#include <vdbslab/Version.h>
#include <vdbslab/render/Camera.h>
#include <vdbslab/render/Image.h>
#include <vdbslab/render/ReferenceRenderer.h>
#include <vdbslab/render/TransferFunction.h>
#include <vdbslab/util/Error.h>

#include <openvdb/openvdb.h>

#include <cmath>
#include <cstdio>
#include <exception>

#ifdef EMBEDDING_WITH_GL
#define GL_GLEXT_PROTOTYPES 1
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/gl.h>
#include <GL/glext.h>
#include <vdbslab/render/SlabRenderer.h>
#include <vdbslab/slab/SlabSet.h>

#include <memory>
#include <stdexcept>
#include <vector>
#endif

namespace {

constexpr double kVoxelMm = 0.7;
constexpr double kLumenRadiusMm = 8.0; // air inside
constexpr double kWallMm = 3.0;        // tissue around it
constexpr double kLengthMm = 60.0;     // along +z, from z = 0

/// The tube as a FloatGrid of HU in world millimetres (index (0, 0, 0) at the world origin).
openvdb::FloatGrid::Ptr makeTube()
{
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->setTransform(openvdb::math::Transform::createLinearTransform(kVoxelMm));
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    const double outer = kLumenRadiusMm + kWallMm;
    const int r = int(std::ceil(outer / kVoxelMm)), n = int(std::ceil(kLengthMm / kVoxelMm));
    auto acc = grid->getAccessor();
    for (int k = 0; k <= n; ++k)
        for (int j = -r; j <= r; ++j)
            for (int i = -r; i <= r; ++i) {
                const double d = std::hypot(i * kVoxelMm, j * kVoxelMm);
                if (d <= kLumenRadiusMm)
                    acc.setValue(openvdb::Coord(i, j, k), -1000.0f);
                else if (d <= outer)
                    acc.setValue(openvdb::Coord(i, j, k), 40.0f);
            }
    return grid;
}

#ifdef EMBEDDING_WITH_GL
/// The host application's side: a headless EGL context with an OpenGL 3.3 core profile.
void makeHostContext()
{
    auto getPlatformDisplay =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    EGLDisplay d = getPlatformDisplay
                       ? getPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr)
                       : eglGetDisplay(EGL_DEFAULT_DISPLAY);
    if (d == EGL_NO_DISPLAY || !eglInitialize(d, nullptr, nullptr) || !eglBindAPI(EGL_OPENGL_API))
        throw std::runtime_error("no EGL display");
    const EGLint ctxAttr[] = {EGL_CONTEXT_MAJOR_VERSION,
                              3,
                              EGL_CONTEXT_MINOR_VERSION,
                              3,
                              EGL_CONTEXT_OPENGL_PROFILE_MASK,
                              EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                              EGL_NONE};
    EGLContext c = eglCreateContext(d, EGL_NO_CONFIG_KHR, EGL_NO_CONTEXT, ctxAttr);
    if (c == EGL_NO_CONTEXT || !eglMakeCurrent(d, EGL_NO_SURFACE, EGL_NO_SURFACE, c))
        throw std::runtime_error("no OpenGL 3.3 core context");
}

/// The lumen (air) of the tube as a BoolGrid: what the slab sets are built from.
openvdb::BoolGrid::Ptr lumenOf(const openvdb::FloatGrid& density)
{
    openvdb::BoolGrid::Ptr lumen = openvdb::BoolGrid::create(false);
    lumen->setTransform(density.transform().copy());
    auto acc = lumen->getAccessor();
    for (auto it = density.cbeginValueOn(); it; ++it)
        if (*it < -500.0f) acc.setValue(it.getCoord(), true);
    return lumen;
}

/// Slab frame into the program's own framebuffer, read back and compared with the same frame
/// rendered into memory and put over the same background. Returns the mean |difference|.
/// `holeFill`, `blendDegrees`, `nearFieldMm`: SlabRenderOptions::holeFillAlpha, switchBlendDegrees
/// and nearFieldMm of both (a near field, like a blend, is composited in memory and drawn over);
/// `holes` and `blended` get the framebuffer frame's hole count and whether it drew two sets.
double renderIntoOwnFramebuffer(const openvdb::FloatGrid::Ptr& tube, const vdbslab::Camera& camera,
                                float holeFill, double blendDegrees, double nearFieldMm, int& covered,
                                std::uint64_t& holes, bool& blended)
{
    if (eglGetCurrentContext() == EGL_NO_CONTEXT) makeHostContext();
    GLuint fbo = 0, tex = 0;
    glGenTextures(1, &tex);
    glBindTexture(GL_TEXTURE_2D, tex);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, camera.width, camera.height, 0, GL_RGBA, GL_UNSIGNED_BYTE,
                 nullptr);
    glGenFramebuffers(1, &fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, tex, 0);
    const float bg[3] = {0.1f, 0.2f, 0.3f};
    glClearColor(bg[0], bg[1], bg[2], 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);

    const openvdb::BoolGrid::Ptr lumen = lumenOf(*tube);
    auto sets = std::make_shared<const vdbslab::SlabSets>(vdbslab::buildSlabSets(*lumen));
    const vdbslab::TransferFunction tf = vdbslab::TransferFunction::preset("ctc");
    vdbslab::SlabRenderOptions o;
    o.useCurrentGlContext = true;
    o.holeFillAlpha = holeFill;
    o.switchBlendDegrees = blendDegrees;
    o.nearFieldMm = nearFieldMm;
    vdbslab::SlabRenderer inGl(tube, lumen, sets, tf, o);
    vdbslab::SlabFrameStats st;
    inGl.renderToFramebuffer(camera, fbo, &st);
    holes = st.holePixels;
    blended = st.fadeAxis >= 0;
    std::vector<unsigned char> px(std::size_t(camera.width) * camera.height * 4);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glReadPixels(0, 0, camera.width, camera.height, GL_RGBA, GL_UNSIGNED_BYTE, px.data());

    o.useCurrentGlContext = false;
    o.compositor = vdbslab::CompositorKind::Cpu;
    vdbslab::SlabRenderer inMemory(tube, lumen, sets, tf, o);
    const vdbslab::Image mem = inMemory.render(camera);
    {
        // A renderer on its own headless context, made and used while the host's is current,
        // must leave the host's current (until 2026-12-23 it replaced it with its own).
        const EGLContext host = eglGetCurrentContext();
        o.compositor = vdbslab::CompositorKind::Gl;
        vdbslab::SlabRenderer headless(tube, lumen, sets, tf, o);
        headless.render(camera);
        if (eglGetCurrentContext() != host)
            throw std::runtime_error("a headless GL renderer left the host's context not current");
    }
    double diff = 0.0;
    covered = 0;
    for (int y = 0; y < camera.height; ++y)
        for (int x = 0; x < camera.width; ++x) {
            const float* m = mem.pixel(x, y);
            const unsigned char* g =
                px.data() + 4 * (std::size_t(camera.height - 1 - y) * camera.width + x); // GL: y up
            covered += m[3] > 0.5f ? 1 : 0;
            for (int c = 0; c < 3; ++c) diff += std::abs((m[c] + (1.0f - m[3]) * bg[c]) - g[c] / 255.0f);
        }
    glDeleteFramebuffers(1, &fbo);
    glDeleteTextures(1, &tex);
    return diff / (3.0 * camera.width * camera.height);
}
#endif

} // namespace

int main()
{
    try {
        openvdb::initialize();
        const openvdb::FloatGrid::Ptr tube = makeTube();

        const vdbslab::ReferenceRenderer renderer(tube, vdbslab::TransferFunction::preset("ctc"));
        // Inside the tube near its start, looking down its axis (+z), image up +y.
        vdbslab::Camera camera =
            vdbslab::Camera::lookAt(openvdb::Vec3d(0.0, 0.0, 5.0), openvdb::Vec3d(0.0, 0.0, kLengthMm),
                                    openvdb::Vec3d(0.0, 1.0, 0.0), 70.0, 128, 128);
        camera.validate();
        vdbslab::ReferenceRenderStats stats;
        const vdbslab::Image image = renderer.render(camera, {}, &stats);

        bool glOk = true;
#ifdef EMBEDDING_WITH_GL
        // Plain; with the holes (and, at 0.99, the walls' translucent rims) cast exactly; from a
        // view 39 degrees off the tube's axis (near the x-z set boundary), with two sets blended;
        // and the defaults' exact near field. The first two composite straight into the framebuffer.
        vdbslab::Camera aside = camera;
        aside.direction = openvdb::Vec3d(0.8, 0.0, 1.0);
        struct Case
        {
            float holeFill;
            double blend;
            const vdbslab::Camera* cam;
            double nearField = 0.0;
        };
        for (const Case& c : {Case{0.0f, 0.0, &camera}, Case{0.99f, 0.0, &camera}, Case{0.99f, 30.0, &aside},
                              Case{0.99f, 0.0, &camera, vdbslab::SlabRenderOptions{}.nearFieldMm}}) {
            int covered = 0;
            std::uint64_t holes = 0;
            bool blended = false;
            const double glDiff = renderIntoOwnFramebuffer(tube, *c.cam, c.holeFill, c.blend, c.nearField,
                                                           covered, holes, blended);
            const bool ok = covered > 0 && glDiff <= 3.0 / 255.0 && (c.holeFill > 0.0f) == (holes > 0) &&
                            blended == (c.blend > 0.0);
            glOk = glOk && ok;
            std::printf(
                "slab renderer into the program's GL framebuffer, hole fill %.2f, blend %.0f deg, near "
                "field %.0f mm: %d pixels covered, %llu cast, %s, mean |GL - memory| %.5f: %s\n",
                c.holeFill, c.blend, c.nearField, covered, static_cast<unsigned long long>(holes),
                blended ? "two sets" : "one set", glDiff, ok ? "ok" : "FAILED");
        }
#endif

        int hit = 0;
        double alphaSum = 0.0;
        for (int y = 0; y < image.height; ++y)
            for (int x = 0; x < image.width; ++x) {
                const float a = image.pixel(x, y)[3];
                alphaSum += a;
                if (a > 0.5f) ++hit;
            }
        const int pixels = image.width * image.height;
        const bool nan = vdbslab::hasNaN(image);
        const bool ok = image.width == 128 && image.height == 128 && hit > 0 && !nan;
        std::printf("vdbslab %s embedding: %dx%d frame of a %llu-voxel tube, %d of %d pixels hit, mean "
                    "alpha %.3f, %llu samples, NaN %s: %s\n",
                    vdbslab::version(), image.width, image.height,
                    static_cast<unsigned long long>(tube->activeVoxelCount()), hit, pixels, alphaSum / pixels,
                    static_cast<unsigned long long>(stats.samples), nan ? "yes" : "no", ok ? "ok" : "FAILED");
        return ok && glOk ? 0 : 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vdbslab embedding: %s\n", e.what());
        return 1;
    }
}
