// vdbslab (internal): the OpenGL compositor (Li et al. 2001, sec. 6: slab images as textures
// kept resident, texture-mapped onto warp meshes, blended). OpenGL 3.3 core on an EGL context that
// needs no window system: the EGL device platform (NVIDIA and Mesa GPU drivers), else Mesa's
// surfaceless platform (llvmpipe), else the default display. Front-to-back blending with
// premultiplied alpha (glBlendFunc(ONE_MINUS_DST_ALPHA, ONE)), the same order and texture rules
// as CpuCompositor.
#include "render/Compositor.h"
#include "render/LruCache.h"

#include <vdbslab/util/Error.h>

#define GL_GLEXT_PROTOTYPES 1
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/gl.h>
#include <GL/glext.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

namespace vdbslab::render_detail {

namespace {

// Deferred shading (SlabRenderOptions::deferredShading): the colour texture is unlit, a second
// texture holds the opacity-weighted normal sums (bytes 128 + 127 n, alpha in A), and each fragment
// is lit by the headlight of its own ray, the CPU compositor's headlight4 (CpuCompositor.cpp) in
// camera space: the ray is the fragment's camera-space position (perspective) or +z (ortho), the
// triangle's normal comes from the derivatives of that position. Both programs share the vertex
// shader (the plain one leaves vCam unused).
const char* kVertexShader = R"(#version 330 core
uniform mat4 uIndexToClip;
uniform mat4 uIndexToCamera;
uniform vec2 uTexSize;
layout(location = 0) in vec3 aPos;
layout(location = 1) in vec2 aTexel;
out vec2 vTex;
out vec3 vCam;
void main() {
    vTex = aTexel / uTexSize;
    vCam = (uIndexToCamera * vec4(aPos, 1.0)).xyz;
    gl_Position = uIndexToClip * vec4(aPos, 1.0);
})";

const char* kFragmentShader = R"(#version 330 core
uniform sampler2D uTex;
in vec2 vTex;
out vec4 color;
void main() { color = texture(uTex, vTex); })";

const char* kLitFragmentShader = R"(#version 330 core
uniform sampler2D uTex;
uniform sampler2D uNormal;
uniform mat3 uWorldToCamera;
uniform vec4 uLight; // ambient, diffuse, specular, shininess
uniform int uOrtho;
in vec2 vTex;
in vec3 vCam;
out vec4 color;
void main() {
    vec4 c = texture(uTex, vTex);
    vec3 n = uWorldToCamera * ((texture(uNormal, vTex).rgb * 255.0 - 128.0) / 127.0);
    vec3 tri = cross(dFdx(vCam), dFdy(vCam));
    float tl = length(tri);
    tri = tl > 0.0 ? tri / tl : vec3(0.0);
    float deficit = max(c.a - length(n), 0.0);
    n += (dot(n, tri) < 0.0 ? -deficit : deficit) * tri;
    vec3 v = uOrtho != 0 ? vec3(0.0, 0.0, 1.0) : vCam;
    float nn = dot(n, n);
    float ndl = nn > 1e-12 ? min(1.0, abs(dot(n, v)) * inversesqrt(nn * dot(v, v))) : 1.0;
    float spec = ndl > 0.0 ? pow(ndl, uLight.w) : (uLight.w == 0.0 ? 1.0 : 0.0);
    color = vec4(min(c.rgb * (uLight.x + uLight.y * ndl) + uLight.z * spec * c.a, vec3(c.a)), c.a);
})";

// Embedding: the finished frame goes over the caller's framebuffer with premultiplied "over".
const char* kBlitVertexShader = R"(#version 330 core
void main() {
    vec2 p = vec2(float((gl_VertexID & 1) * 4 - 1), float((gl_VertexID & 2) * 2 - 1));
    gl_Position = vec4(p, 0.0, 1.0);
})";

const char* kBlitFragmentShader = R"(#version 330 core
uniform sampler2D uFrame;
out vec4 color;
void main() { color = texelFetch(uFrame, ivec2(gl_FragCoord.xy), 0); })";

[[noreturn]] void fail(const std::string& what)
{
    throw Error("GL compositor: " + what);
}

GLuint compile(GLenum type, const char* src)
{
    const GLuint s = glCreateShader(type);
    glShaderSource(s, 1, &src, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[1024] = {0};
        glGetShaderInfoLog(s, sizeof(log) - 1, nullptr, log);
        fail(std::string("shader does not compile: ") + log);
    }
    return s;
}

struct GlTexture
{
    GLuint id = 0;
    GLuint normal = 0; ///< deferred shading's normal texels, or 0
    ~GlTexture()
    {
        if (id) glDeleteTextures(1, &id);
        if (normal) glDeleteTextures(1, &normal);
    }
};

/// A linear, edge-clamped RGBA8 texture of the slab image's texels (their border left out).
GLuint uploadTexels(const BorderedTexels& texels)
{
    GLuint id = 0;
    glGenTextures(1, &id);
    glBindTexture(GL_TEXTURE_2D, id);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glPixelStorei(GL_UNPACK_ROW_LENGTH, texels.stride()); // the texels, not the border
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, texels.width(), texels.height(), 0, GL_RGBA, GL_UNSIGNED_BYTE,
                 texels.at(0, 0));
    glPixelStorei(GL_UNPACK_ROW_LENGTH, 0);
    return id;
}

struct GlMeshBuffer
{
    GLuint vbo = 0;
    std::uint64_t key = 0; ///< the full identity (the cache key is a hash of it)
    std::uint32_t level = 0;
    ~GlMeshBuffer()
    {
        if (vbo) glDeleteBuffers(1, &vbo);
    }
};

/// What is current on the calling thread, to put back after using the own context.
struct CallerContext
{
    EGLDisplay display = eglGetCurrentDisplay();
    EGLContext context = eglGetCurrentContext();
    EGLSurface draw = eglGetCurrentSurface(EGL_DRAW), read = eglGetCurrentSurface(EGL_READ);

    /// Makes the caller's context current again, or releases `own`'s when the caller had none.
    void restore(EGLDisplay own) const
    {
        if (context != EGL_NO_CONTEXT)
            eglMakeCurrent(display, draw, read, context);
        else
            eglMakeCurrent(own, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    }
};

} // namespace

struct GlCompositor::Impl
{
    EGLDisplay display = EGL_NO_DISPLAY;
    EGLContext context = EGL_NO_CONTEXT;
    bool owned = false;
    std::string renderer;
    GLuint program = 0, litProgram = 0, blitProgram = 0, vao = 0, ibo = 0, fbo = 0, colour = 0;
    GLint uMatrix = -1, uTexSize = -1, uTex = -1;
    GLint uLitMatrix = -1, uLitCamera = -1, uLitTexSize = -1, uLitTex = -1, uLitNormal = -1, uLitWorld = -1,
          uLitLight = -1, uLitOrtho = -1;
    int fbW = 0, fbH = 0;
    LruCache<GlTexture> textures{std::size_t(256) << 20};
    LruCache<GlMeshBuffer> buffers{std::size_t(256) << 20};
    std::vector<std::uint32_t> indices;
    std::vector<float> readback;
    Image hostFrame; ///< compositeInto's read-back frame, when it is changed before the blit

    static GLuint link(const char* vsSrc, const char* fsSrc)
    {
        const GLuint vs = compile(GL_VERTEX_SHADER, vsSrc), fs = compile(GL_FRAGMENT_SHADER, fsSrc);
        const GLuint p = glCreateProgram();
        glAttachShader(p, vs);
        glAttachShader(p, fs);
        glLinkProgram(p);
        glDeleteShader(vs);
        glDeleteShader(fs);
        GLint ok = 0;
        glGetProgramiv(p, GL_LINK_STATUS, &ok);
        if (!ok) fail("shader program does not link");
        return p;
    }

    /// Makes the own context current on the calling thread for one call, then puts back what was
    /// current before (the caller's EGL context, or none). Without it the context stayed current on
    /// the thread that made it: any other thread then failed (EGL_BAD_ACCESS), so a renderer could
    /// not change threads between frames (a Python thread pool, a GUI's worker), and a host's own
    /// context on the calling thread was replaced by ours. Costs two eglMakeCurrent a call
    /// (docs/slab-renderer.md). Embedded (not owned): the caller's context is used as it is.
    class Current
    {
    public:
        /// `mustSwitch` false: report failure through ok() instead of throwing (the destructor).
        explicit Current(Impl& im, bool mustSwitch = true) : mDisplay(im.display)
        {
            if (!im.owned || mCaller.context == im.context) return; // embedded, or ours already (nested)
            if (eglMakeCurrent(im.display, EGL_NO_SURFACE, EGL_NO_SURFACE, im.context)) {
                mSwitched = true;
                return;
            }
            mOk = false;
            if (!mustSwitch) return;
            const EGLint err = eglGetError();
            if (err == EGL_BAD_ACCESS)
                fail("the headless GL context is current on another thread: a renderer is used by one "
                     "thread at a time");
            fail("eglMakeCurrent failed (EGL error " + std::to_string(err) + ")");
        }
        ~Current()
        {
            if (mSwitched) mCaller.restore(mDisplay);
        }
        Current(const Current&) = delete;
        Current& operator=(const Current&) = delete;
        bool ok() const { return mOk; }

    private:
        CallerContext mCaller;
        EGLDisplay mDisplay;
        bool mSwitched = false, mOk = true;
    };

    void init()
    {
        const char* r = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
        if (!r) fail("no current GL context");
        renderer = r;
        GLint major = 0, minor = 0;
        glGetIntegerv(GL_MAJOR_VERSION, &major);
        glGetIntegerv(GL_MINOR_VERSION, &minor);
        if (major * 10 + minor < 33)
            fail("OpenGL 3.3 core is required, the context has " + std::to_string(major) + "." +
                 std::to_string(minor));
        program = link(kVertexShader, kFragmentShader);
        blitProgram = link(kBlitVertexShader, kBlitFragmentShader);
        uMatrix = glGetUniformLocation(program, "uIndexToClip");
        uTexSize = glGetUniformLocation(program, "uTexSize");
        uTex = glGetUniformLocation(program, "uTex");
        litProgram = link(kVertexShader, kLitFragmentShader);
        uLitMatrix = glGetUniformLocation(litProgram, "uIndexToClip");
        uLitCamera = glGetUniformLocation(litProgram, "uIndexToCamera");
        uLitTexSize = glGetUniformLocation(litProgram, "uTexSize");
        uLitTex = glGetUniformLocation(litProgram, "uTex");
        uLitNormal = glGetUniformLocation(litProgram, "uNormal");
        uLitWorld = glGetUniformLocation(litProgram, "uWorldToCamera");
        uLitLight = glGetUniformLocation(litProgram, "uLight");
        uLitOrtho = glGetUniformLocation(litProgram, "uOrtho");
        glGenVertexArrays(1, &vao);
        glGenBuffers(1, &ibo);
    }

    void ensureFramebuffer(int w, int h)
    {
        if (fbo && w == fbW && h == fbH) return;
        if (!fbo) glGenFramebuffers(1, &fbo);
        if (colour) glDeleteTextures(1, &colour);
        glGenTextures(1, &colour);
        glBindTexture(GL_TEXTURE_2D, colour);
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, w, h, 0, GL_RGBA, GL_FLOAT, nullptr);
        // No mipmaps: without these the texture is incomplete and the embedding blit reads zeros.
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
        glBindFramebuffer(GL_FRAMEBUFFER, fbo);
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, colour, 0);
        if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
            fail("the RGBA32F framebuffer is incomplete");
        fbW = w, fbH = h;
    }

    void draw(const CameraMap& cam, const std::vector<DrawItem>& items, CompositeStats& stats,
              const ShadingParameters* deferred);
    /// Clears the own framebuffer, writes `front` into it (when given) and composites the items.
    void drawOwn(const CameraMap& cam, const std::vector<DrawItem>& items, CompositeStats& stats,
                 const Image* front, const ShadingParameters* deferred)
    {
        ensureFramebuffer(cam.width, cam.height);
        glBindFramebuffer(GL_FRAMEBUFFER, fbo);
        glClearColor(0, 0, 0, 0);
        glClear(GL_COLOR_BUFFER_BIT);
        if (front) {
            if (front->width != cam.width || front->height != cam.height) fail("front image size differs");
            writeOwn(*front, stats);
        }
        draw(cam, items, stats, deferred);
    }

    /// The own framebuffer (bound) into `out`'s RGBA, top row first (GL rows start at the bottom).
    void readOwn(Image& out)
    {
        const std::size_t row = std::size_t(out.width) * 4;
        readback.resize(row * std::size_t(out.height));
        glPixelStorei(GL_PACK_ALIGNMENT, 4);
        glReadPixels(0, 0, out.width, out.height, GL_RGBA, GL_FLOAT, readback.data());
        for (int y = 0; y < out.height; ++y)
            std::memcpy(out.rgba.data() + std::size_t(y) * row,
                        readback.data() + std::size_t(out.height - 1 - y) * row, row * sizeof(float));
    }

    /// Draws the own framebuffer over `fbo` (premultiplied "over"), then binds `restore` again.
    void blitOwnTo(unsigned int fbo, int width, int height, unsigned int restore);

    /// `image`'s RGBA into the own framebuffer's colour texture (the inverse of readOwn).
    void writeOwn(const Image& image, CompositeStats& stats)
    {
        const std::size_t row = std::size_t(image.width) * 4;
        readback.resize(row * std::size_t(image.height));
        for (int y = 0; y < image.height; ++y)
            std::memcpy(readback.data() + std::size_t(image.height - 1 - y) * row,
                        image.rgba.data() + std::size_t(y) * row, row * sizeof(float));
        glBindTexture(GL_TEXTURE_2D, colour);
        glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, image.width, image.height, GL_RGBA, GL_FLOAT,
                        readback.data());
        stats.bytesUploaded += row * std::size_t(image.height) * sizeof(float);
    }

    ~Impl()
    {
        // Embedded (not owned): the caller's context must be current when the renderer dies.
        Current current(*this, false);
        if (!current.ok()) {
            // Owned, but another thread holds the context (against the contract): deleting names
            // here would hit whatever context this thread has. The GL objects die with the context
            // in eglDestroyContext; the caches' host-side records are left to leak.
            new LruCache<GlTexture>(std::move(textures));
            new LruCache<GlMeshBuffer>(std::move(buffers));
        } else {
            textures.clear();
            buffers.clear();
            if (program) glDeleteProgram(program);
            if (litProgram) glDeleteProgram(litProgram);
            if (blitProgram) glDeleteProgram(blitProgram);
            if (vao) glDeleteVertexArrays(1, &vao);
            if (ibo) glDeleteBuffers(1, &ibo);
            if (colour) glDeleteTextures(1, &colour);
            if (fbo) glDeleteFramebuffers(1, &fbo);
        }
        if (owned && context != EGL_NO_CONTEXT) eglDestroyContext(display, context);
    }
};

namespace {

/// Index space -> camera space, the camera map x -> A x + b as a column-major 4x4 matrix.
void cameraMatrix(const CameraMap& cam, double out[16])
{
    for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 3; ++c) out[c * 4 + r] = r < 3 ? cam.A[r][c] : 0.0;
        out[12 + r] = r < 3 ? cam.b[r] : 1.0;
    }
}

/// Index space -> clip space: the camera map followed by the projection (GL: y up, z into [-1, 1]).
void clipMatrix(const CameraMap& cam, float out[16])
{
    const double n = cam.zNear, f = std::max(cam.zNear * 1e7, 1e7);
    double P[4][4] = {{0}};
    P[0][0] = 1.0 / cam.halfW;
    P[1][1] = 1.0 / cam.halfH;
    if (cam.ortho) {
        P[2][2] = 2.0 / (f - n), P[2][3] = -(f + n) / (f - n), P[3][3] = 1.0;
    } else {
        P[2][2] = (f + n) / (f - n), P[2][3] = -2.0 * f * n / (f - n), P[3][2] = 1.0;
    }
    double M[16];
    cameraMatrix(cam, M);
    for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) {
            double s = 0;
            for (int k = 0; k < 4; ++k) s += P[r][k] * M[c * 4 + k];
            out[c * 4 + r] = float(s); // column-major
        }
}

EGLDisplay tryDisplay(EGLDisplay d, EGLContext& ctx)
{
    if (d == EGL_NO_DISPLAY) return EGL_NO_DISPLAY;
    EGLint major = 0, minor = 0;
    if (!eglInitialize(d, &major, &minor)) return EGL_NO_DISPLAY;
    if (!eglBindAPI(EGL_OPENGL_API)) return EGL_NO_DISPLAY;
    const EGLint cfgAttr[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLConfig cfg = nullptr;
    EGLint n = 0;
    const char* ext = eglQueryString(d, EGL_EXTENSIONS);
    const bool noConfig = ext && std::strstr(ext, "EGL_KHR_no_config_context");
    if (!noConfig && (!eglChooseConfig(d, cfgAttr, &cfg, 1, &n) || n < 1)) return EGL_NO_DISPLAY;
    const EGLint ctxAttr[] = {EGL_CONTEXT_MAJOR_VERSION,
                              3,
                              EGL_CONTEXT_MINOR_VERSION,
                              3,
                              EGL_CONTEXT_OPENGL_PROFILE_MASK,
                              EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                              EGL_NONE};
    ctx = eglCreateContext(d, noConfig ? EGL_NO_CONFIG_KHR : cfg, EGL_NO_CONTEXT, ctxAttr);
    if (ctx == EGL_NO_CONTEXT) return EGL_NO_DISPLAY;
    if (!eglMakeCurrent(d, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx)) {
        eglDestroyContext(d, ctx);
        ctx = EGL_NO_CONTEXT;
        return EGL_NO_DISPLAY;
    }
    return d;
}

} // namespace

void GlCompositor::Impl::draw(const CameraMap& cam, const std::vector<DrawItem>& items, CompositeStats& stats,
                              const ShadingParameters* deferred)
{
    float matrix[16];
    clipMatrix(cam, matrix);
    if (deferred)
        for (const DrawItem& d : items)
            if (d.image->normal.width() != d.image->rgba.width() ||
                d.image->normal.height() != d.image->rgba.height())
                fail("deferred shading needs every slab image's normal texels");
    glViewport(0, 0, cam.width, cam.height);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_CULL_FACE);
    glEnable(GL_BLEND);
    glBlendFuncSeparate(GL_ONE_MINUS_DST_ALPHA, GL_ONE, GL_ONE_MINUS_DST_ALPHA, GL_ONE);
    if (deferred) {
        double cameraD[16];
        cameraMatrix(cam, cameraD);
        float camera[16], world[9];
        std::copy(cameraD, cameraD + 16, camera);
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) world[c * 3 + r] = float(cam.basis[r][c]);
        glUseProgram(litProgram);
        glUniformMatrix4fv(uLitMatrix, 1, GL_FALSE, matrix);
        glUniformMatrix4fv(uLitCamera, 1, GL_FALSE, camera);
        glUniformMatrix3fv(uLitWorld, 1, GL_FALSE, world);
        glUniform4f(uLitLight, deferred->ambient, deferred->diffuse, deferred->specular, deferred->shininess);
        glUniform1i(uLitOrtho, cam.ortho ? 1 : 0);
        glUniform1i(uLitTex, 0);
        glUniform1i(uLitNormal, 1);
    } else {
        glUseProgram(program);
        glUniformMatrix4fv(uMatrix, 1, GL_FALSE, matrix);
        glUniform1i(uTex, 0);
    }
    glActiveTexture(GL_TEXTURE0);
    glBindVertexArray(vao);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
    // Per frame the draw order changes (it depends on the eye): all indices in one upload.
    std::size_t total = 0;
    for (const DrawItem& d : items) total += std::size_t(d.triangles) * 3;
    indices.resize(total);
    std::size_t at = 0;
    for (const DrawItem& d : items)
        for (std::uint32_t k = 0; k < d.triangles; ++k)
            for (int c = 0; c < 3; ++c) indices[at++] = d.mesh->triangles[3 * d.order[k] + std::uint32_t(c)];
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, GLsizeiptr(total * 4), indices.data(), GL_STREAM_DRAW);
    stats.bytesUploaded += total * 4;

    std::vector<std::shared_ptr<const GlTexture>> holdT;
    std::vector<std::shared_ptr<const GlMeshBuffer>> holdB;
    at = 0;
    for (const DrawItem& d : items) {
        std::shared_ptr<const GlTexture> tex = textures.find(d.textureKey);
        const int tw = d.image->proj.width, th = d.image->proj.height;
        if (tex && (tex->normal != 0) != (deferred != nullptr)) tex = nullptr; // the other kind: replaced
        if (tex) {
            ++stats.textureHits;
        } else {
            ++stats.textureMisses;
            auto t = std::make_shared<GlTexture>();
            t->id = uploadTexels(d.image->rgba);
            if (deferred) t->normal = uploadTexels(d.image->normal);
            const std::size_t bytes = std::size_t(tw) * th * (deferred ? 8 : 4);
            stats.bytesUploaded += bytes;
            const std::uint64_t ev = textures.evictions;
            textures.insert(d.textureKey, t, bytes);
            stats.textureEvictions += textures.evictions - ev;
            tex = t;
        }
        holdT.push_back(tex);
        const std::uint64_t meshKey = d.textureKey * 0x9E3779B97F4A7C15ull + d.meshLevel;
        std::shared_ptr<const GlMeshBuffer> buf = buffers.find(meshKey);
        if (buf && (buf->key != d.textureKey || buf->level != d.meshLevel)) buf = nullptr; // hash collision
        if (!buf) {
            auto b = std::make_shared<GlMeshBuffer>();
            b->key = d.textureKey, b->level = d.meshLevel;
            const WarpMesh& m = *d.mesh;
            std::vector<float> v(m.position.size() * 5);
            for (std::size_t i = 0; i < m.position.size(); ++i) {
                v[5 * i] = m.position[i][0], v[5 * i + 1] = m.position[i][1], v[5 * i + 2] = m.position[i][2];
                v[5 * i + 3] = m.texel[i][0], v[5 * i + 4] = m.texel[i][1];
            }
            glGenBuffers(1, &b->vbo);
            glBindBuffer(GL_ARRAY_BUFFER, b->vbo);
            glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(v.size() * 4), v.data(), GL_STATIC_DRAW);
            stats.bytesUploaded += v.size() * 4;
            buffers.insert(meshKey, b, v.size() * 4);
            buf = b;
        }
        holdB.push_back(buf);
        if (deferred) {
            glActiveTexture(GL_TEXTURE1);
            glBindTexture(GL_TEXTURE_2D, tex->normal);
            glActiveTexture(GL_TEXTURE0);
        }
        glBindTexture(GL_TEXTURE_2D, tex->id);
        glBindBuffer(GL_ARRAY_BUFFER, buf->vbo);
        glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 20, nullptr);
        glVertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, 20, reinterpret_cast<const void*>(12));
        glEnableVertexAttribArray(0);
        glEnableVertexAttribArray(1);
        glUniform2f(deferred ? uLitTexSize : uTexSize, float(tw), float(th));
        glDrawElements(GL_TRIANGLES, GLsizei(d.triangles) * 3, GL_UNSIGNED_INT,
                       reinterpret_cast<const void*>(at * 4));
        at += std::size_t(d.triangles) * 3;
        stats.triangles += d.triangles;
    }
    stats.gpuCacheBytes = textures.bytes() + buffers.bytes();
    glBindVertexArray(0);
    const GLenum err = glGetError();
    if (err != GL_NO_ERROR) fail("GL error " + std::to_string(err) + " while compositing");
}

GlCompositor::GlCompositor(std::unique_ptr<Impl> impl) : mImpl(std::move(impl)) {}
GlCompositor::~GlCompositor() = default;

std::unique_ptr<GlCompositor> GlCompositor::createHeadless()
{
    const CallerContext caller; // tryDisplay makes each context it tries current
    auto im = std::make_unique<Impl>();
    EGLContext ctx = EGL_NO_CONTEXT;
    EGLDisplay d = EGL_NO_DISPLAY;
    auto getPlatformDisplay =
        reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    auto queryDevices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
    if (getPlatformDisplay && queryDevices) {
        EGLDeviceEXT devices[16];
        EGLint n = 0;
        if (queryDevices(16, devices, &n))
            for (EGLint i = 0; i < n && d == EGL_NO_DISPLAY; ++i)
                d = tryDisplay(getPlatformDisplay(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr), ctx);
    }
    if (d == EGL_NO_DISPLAY && getPlatformDisplay)
        d = tryDisplay(getPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr), ctx);
    if (d == EGL_NO_DISPLAY) d = tryDisplay(eglGetDisplay(EGL_DEFAULT_DISPLAY), ctx);
    if (d == EGL_NO_DISPLAY)
        fail("no EGL display gives an OpenGL 3.3 core context (device, surfaceless, default)");
    im->display = d, im->context = ctx, im->owned = true;
    try {
        im->init();
    } catch (...) {
        caller.restore(d);
        throw;
    }
    caller.restore(d);
    return std::unique_ptr<GlCompositor>(new GlCompositor(std::move(im)));
}

std::unique_ptr<GlCompositor> GlCompositor::createForCurrentContext()
{
    auto im = std::make_unique<Impl>();
    im->init();
    return std::unique_ptr<GlCompositor>(new GlCompositor(std::move(im)));
}

std::string GlCompositor::renderer() const
{
    return mImpl->renderer;
}

bool GlCompositor::isSoftware() const
{
    const std::string& r = mImpl->renderer;
    return r.find("llvmpipe") != std::string::npos || r.find("softpipe") != std::string::npos ||
           r.find("swrast") != std::string::npos || r.find("Software") != std::string::npos;
}

void GlCompositor::setCacheBudget(std::size_t bytes)
{
    Impl::Current current(*mImpl);
    mImpl->textures = LruCache<GlTexture>(bytes);
    mImpl->buffers = LruCache<GlMeshBuffer>(bytes);
}

void GlCompositor::clearCache()
{
    Impl::Current current(*mImpl);
    mImpl->textures.clear();
    mImpl->buffers.clear();
}

void GlCompositor::composite(const CameraMap& cam, const std::vector<DrawItem>& items, Image& out,
                             CompositeStats& stats, const Image* front, const ShadingParameters* deferred)
{
    Impl& im = *mImpl;
    Impl::Current current(im);
    im.drawOwn(cam, items, stats, front, deferred);
    const std::size_t pixels = std::size_t(cam.width) * cam.height;
    if (out.width == cam.width && out.height == cam.height && out.rgba.size() == 4 * pixels &&
        out.depth.size() == pixels)
        std::fill(out.depth.begin(), out.depth.end(), Image::kNoHit); // RGBA is overwritten below
    else
        out = Image(cam.width, cam.height);
    im.readOwn(out);
}

void GlCompositor::compositeInto(unsigned int fbo, const CameraMap& cam, const std::vector<DrawItem>& items,
                                 CompositeStats& stats, const Image* front, const ShadingParameters* deferred,
                                 const std::function<bool(Image&)>& beforeBlit)
{
    Impl& im = *mImpl;
    Impl::Current current(im);
    GLint previous = 0;
    glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &previous);
    im.drawOwn(cam, items, stats, front, deferred);
    if (beforeBlit) { // e.g. the hole fill: on the host, the composited frame as render() returns it
        Image& frame = im.hostFrame; // reused: no new 5 MB image per frame
        if (frame.width != cam.width || frame.height != cam.height)
            frame = Image(cam.width, cam.height);
        else
            std::fill(frame.depth.begin(), frame.depth.end(), Image::kNoHit); // RGBA is read back
        im.readOwn(frame);
        if (beforeBlit(frame)) im.writeOwn(frame, stats);
    }
    im.blitOwnTo(fbo, cam.width, cam.height, GLuint(previous));
}

void GlCompositor::present(unsigned int fbo, const Image& frame)
{
    Impl& im = *mImpl;
    Impl::Current current(im);
    GLint previous = 0;
    glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &previous);
    im.ensureFramebuffer(frame.width, frame.height);
    CompositeStats unused;
    im.writeOwn(frame, unused);
    im.blitOwnTo(fbo, frame.width, frame.height, GLuint(previous));
}

void GlCompositor::Impl::blitOwnTo(unsigned int fbo, int width, int height, unsigned int restore)
{
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glViewport(0, 0, width, height);
    glEnable(GL_BLEND);
    glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    glUseProgram(blitProgram);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, colour);
    glUniform1i(glGetUniformLocation(blitProgram, "uFrame"), 0);
    glBindVertexArray(vao);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glBindVertexArray(0);
    glBindFramebuffer(GL_FRAMEBUFFER, GLuint(restore));
    const GLenum err = glGetError();
    if (err != GL_NO_ERROR)
        fail("GL error " + std::to_string(err) + " while drawing into framebuffer " + std::to_string(fbo));
}

} // namespace vdbslab::render_detail
