// vdbslab: transfer functions by name: a preset, or a JSON file of control points that a user
// writes (or starts from a preset's, transferFunctionToJson), for render, flythrough, bench and
// the Python renderers.
//
// The file:
//   {"format": "vdbslab_transfer_function", "version": 1, "name": "bright wall",
//    "reference_step_voxels": 1.0,
//    "points": [[-1024, 0, 0, 0, 0], [-550, 0.9, 0.6, 0.5, 0.6], [100, 0.85, 0.6, 0.5, 1]]}
// Each point is [HU, r, g, b, opacity], colour not premultiplied, all but HU in [0, 1]; opacity per
// `reference_step_voxels` (default 1) as in TransferFunction. "format", "version", "name" and the
// step may be left out (the name is then the file's stem).
#pragma once

#include <vdbslab/render/TransferFunction.h>

#include <string>

namespace vdbslab {

/// True when `presetOrPath` names a preset or a .json file (any case): what loadTransferFunction
/// would try to load (a command's usage check; whether the file reads is loadTransferFunction's).
bool namesTransferFunction(const std::string& presetOrPath);

/// A preset (TransferFunction::presetNames) by its name, or the transfer function of a JSON file
/// (a name ending in .json). Throws InputError naming the file (or the unknown preset) and the
/// cause: missing, not a regular file, over 1 MiB, malformed, no points or over 4096, a value
/// outside its range.
TransferFunction loadTransferFunction(const std::string& presetOrPath);

/// Parses the JSON text above; `source` names it in errors (InputError).
TransferFunction transferFunctionFromJson(const std::string& text, const std::string& source);

/// The JSON text of `tf` (what transferFunctionFromJson reads back to the same points).
std::string transferFunctionToJson(const TransferFunction& tf);

} // namespace vdbslab
