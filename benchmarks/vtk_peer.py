#!/usr/bin/python3
"""VTK peer of the reference-renderer benchmark (issue 4).

Renders a raw float32 volume written by bench_reference_peers or `vdbslab bench --peers` (both
through vdbslab/bench/PeerRenderers.cpp) with VTK's CPU ray caster
(vtkFixedPointVolumeRayCastMapper), the same cameras, image size, sample distance, transfer
function and Phong headlight, and prints one JSON line with the time per frame. The scene has
either one camera ("eye", "lookat", "up"; rendered "frames" times) or a list "cameras" (each
rendered once, after a warm-up frame of the first).
Needs an X display for the render window: run under `xvfb-run -a`.

    xvfb-run -a /usr/bin/python3 benchmarks/vtk_peer.py scene.json out.png
"""
import json
import sys
import time

import numpy as np
import vtk
from vtk.util import numpy_support


def main():
    scene = json.load(open(sys.argv[1]))
    out_png = sys.argv[2]
    nx, ny, nz = scene["dims"]
    data = np.fromfile(scene["raw"], dtype="<f4")
    assert data.size == nx * ny * nz, "raw size does not match dims"
    image = vtk.vtkImageData()
    image.SetDimensions(nx, ny, nz)
    image.SetSpacing(*scene["spacing"])
    image.SetOrigin(*scene["origin"])
    # The raw file is x fastest, as VTK expects.
    arr = numpy_support.numpy_to_vtk(data, deep=True, array_type=vtk.VTK_FLOAT)
    image.GetPointData().SetScalars(arr)

    color = vtk.vtkColorTransferFunction()
    opacity = vtk.vtkPiecewiseFunction()
    for p in scene["tf"]:
        color.AddRGBPoint(p[0], p[1], p[2], p[3])
        opacity.AddPoint(p[0], p[4])
    prop = vtk.vtkVolumeProperty()
    prop.SetColor(color)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(scene["opacity_unit_mm"])
    prop.SetInterpolationTypeToLinear()
    prop.ShadeOn()
    prop.SetAmbient(scene["ambient"])
    prop.SetDiffuse(scene["diffuse"])
    prop.SetSpecular(scene["specular"])
    prop.SetSpecularPower(scene["shininess"])

    mapper = vtk.vtkFixedPointVolumeRayCastMapper()
    mapper.SetInputData(image)
    mapper.SetAutoAdjustSampleDistances(0)
    mapper.SetSampleDistance(scene["step_mm"])
    mapper.SetImageSampleDistance(1.0)
    mapper.SetNumberOfThreads(scene.get("threads", 2))

    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)
    renderer = vtk.vtkRenderer()
    renderer.AddVolume(volume)
    renderer.SetBackground(0, 0, 0)
    renderer.LightFollowCameraOn()   # the default light is a headlight
    cam = renderer.GetActiveCamera()
    cameras = scene.get("cameras") or [
        {"eye": scene["eye"], "lookat": scene["lookat"], "up": scene["up"]}] * scene.get("frames", 5)

    def place(c):
        cam.SetPosition(*c["eye"])
        cam.SetFocalPoint(*c["lookat"])
        cam.SetViewUp(*c["up"])
        cam.SetClippingRange(near, 1e4)
        cam.Modified()

    near = max(scene.get("near_mm", 0.0), 0.01)
    place(cameras[0])
    cam.SetViewAngle(scene["fov"])   # vertical, degrees, like ours
    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.AddRenderer(renderer)
    window.SetSize(scene["width"], scene["height"])

    window.Render()   # warm-up: builds the mapper's min/max volume and gradients
    frames = len(cameras)
    times = []
    cpu0 = time.process_time()  # all threads of the process
    for c in cameras:
        place(c)
        t0 = time.perf_counter()
        window.Render()
        times.append(1e3 * (time.perf_counter() - t0))
    cpu_ms = 1e3 * (time.process_time() - cpu0) / frames
    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.SetInputBufferTypeToRGBA()
    grab.ReadFrontBufferOff()
    grab.Update()
    writer = vtk.vtkPNGWriter()
    writer.SetFileName(out_png)
    writer.SetInputConnection(grab.GetOutputPort())
    writer.Write()
    print(json.dumps({"peer": "vtkFixedPointVolumeRayCastMapper", "vtk": vtk.vtkVersion.GetVTKVersion(),
                      "ms_per_frame": sum(times) / len(times), "best_ms": min(times),
                      "median_ms": sorted(times)[len(times) // 2], "cpu_ms_per_frame": cpu_ms,
                      "frames": frames, "per_camera_ms": times}))


if __name__ == "__main__":
    main()
