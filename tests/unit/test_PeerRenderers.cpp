// The benchmark peers (bench/PeerRenderers.h): a peer that is missing, fails or does not apply
// is reported with a reason, never thrown; the VTK script is found through the environment.
#include "TestSupport.h"

#include <vdbslab/asset/Asset.h>
#include <vdbslab/bench/PeerRenderers.h>

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

#include <cstdlib>

using namespace vdbslab;

namespace {

std::vector<Camera> oneCamera()
{
    return {Camera::lookAt({0, 0, -20}, {0, 0, 0}, {0, 1, 0}, 60, 16, 16)};
}

} // namespace

TEST(PeerRenderers, VdbRenderFailureIsReportedNotThrown)
{
    PeerSettings ps;
    ps.workDir = test::outputPath("peers-vdb-render");
    const PeerTiming t = timeVdbRender("/nonexistent/asset.vdb", oneCamera(), ps);
    EXPECT_FALSE(t.ran);
    EXPECT_TRUE(t.ms.empty());
    EXPECT_FALSE(t.note.empty());
    EXPECT_TRUE(t.note.rfind("failed", 0) == 0 || t.note.rfind("not installed", 0) == 0) << t.note;
}

TEST(PeerRenderers, VtkNeedsItsScriptAndAnAxisAlignedGrid)
{
    openvdb::initialize();
    Asset asset;
    asset.density = openvdb::FloatGrid::create(-1000.0f);
    asset.dims = openvdb::Coord(4);
    PeerSettings ps;
    ps.workDir = test::outputPath("peers-vtk");
    ps.vtkScript = "/nonexistent/vtk_peer.py";
    const TransferFunction tf = TransferFunction::preset("ctc");
    PeerTiming t = timeVtk(asset, tf, ShadingParameters{}, oneCamera(), ps);
    EXPECT_FALSE(t.ran);
    EXPECT_NE(t.note.find("not found"), std::string::npos) << t.note;

    ps.vtkScript = findVtkPeerScript(); // the source tree's, in a build tree
    if (ps.vtkScript.empty()) GTEST_SKIP() << "vtk_peer.py not found";
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    m.setToRotation(openvdb::Vec3d(0, 0, 1), 0.3);
    asset.density->setTransform(openvdb::math::Transform::createLinearTransform(m));
    t = timeVtk(asset, tf, ShadingParameters{}, oneCamera(), ps);
    EXPECT_FALSE(t.ran);
    EXPECT_NE(t.note.find("axis-aligned"), std::string::npos) << t.note;
}

TEST(PeerRenderers, VtkScriptFromTheEnvironment)
{
    ::setenv("VDBSLAB_VTK_PEER", "/some/where/vtk_peer.py", 1);
    EXPECT_EQ(findVtkPeerScript(), "/some/where/vtk_peer.py");
    ::unsetenv("VDBSLAB_VTK_PEER");
    const std::string found = findVtkPeerScript();
    if (!found.empty()) {
        EXPECT_NE(found.find("vtk_peer.py"), std::string::npos);
    }
}
