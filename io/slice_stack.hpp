// Label images as slice stacks: PNG or TIFF files (8- or 16-bit, single-channel; a TIFF may hold
// every slice as pages), described by a sidecar JSON, read through OpenCV's imgcodecs.
//
// The sidecar (docs/labels.md):
//   {"files": ["s000.png", ...]  or  "file": "stack.tif",       paths relative to the sidecar
//    "pixel_spacing_mm": [along a row, down a column],
//    "slice_spacing_mm": 2.5  or  "slice_positions_mm": [...],  along row × column, evenly spaced
//    "origin_mm": [x, y, z],          the centre of the first slice's first pixel (default 0)
//    "row_direction": [1, 0, 0], "column_direction": [0, 1, 0],   unit, orthogonal (defaults)
//    "frame": "LPS" or "RAS"}         the frame of origin and directions (default LPS, DICOM's)
// An LPS stack is turned into RAS (x and y negated), the frame of every label image here.
#pragma once
#include <string>
#include <vector>

#include "io/label_image.hpp"

namespace phrenic::io {

// InputError naming the sidecar or the slice's file for: an unreadable sidecar or image, a
// missing or mistyped key, an image that is not single-channel 8- or 16-bit, a slice whose size
// differs from the first's, a zero, negative or non-finite spacing, slice positions that are not
// increasing and evenly spaced, directions that are not unit and orthogonal.
LabelImage read_slice_stack(const std::string& sidecar);

// The files a label image is read from: the NIfTI file itself, or the sidecar and its slices' files
// (what a cache must hash). InputError as read_slice_stack for an unreadable sidecar.
std::vector<std::string> label_image_files(const std::string& path);

// A label image from either form: NIfTI (.nii, .nii.gz) or a slice stack's sidecar (.json).
LabelImage read_label_image(const std::string& path);

// Whether the path names a label image: NIfTI, or a sidecar (.json).
bool is_label_image_path(const std::string& path);

}  // namespace phrenic::io
