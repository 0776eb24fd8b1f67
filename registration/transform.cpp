#include "registration/transform.hpp"

#include <cctype>
#include <stdexcept>

namespace phrenic::registration {

namespace {

// A patient direction as a unit vector of the LPS patient basis (left, posterior, superior),
// and the anatomical axis (0 left-right, 1 posterior-anterior, 2 superior-inferior) it lies on.
struct Direction {
  int axis;
  double sign;
};

bool direction_of(char letter, Direction& d) {
  switch (letter) {
    case 'L': d = {0, +1}; return true;
    case 'R': d = {0, -1}; return true;
    case 'P': d = {1, +1}; return true;
    case 'A': d = {1, -1}; return true;
    case 'S': d = {2, +1}; return true;
    case 'I': d = {2, -1}; return true;
    default: return false;
  }
}

const char* const kAxisName[3] = {"left-right (L/R)", "posterior-anterior (P/A)", "superior-inferior (S/I)"};

}  // namespace

AnatomicalAxes parse_axes(const std::string& code) {
  const std::string quoted = "'" + code + "'";
  const std::string expected =
      " (expected three letters, one of L/R, one of P/A and one of S/I, e.g. LPS or RAS)";
  if (code.size() != 3)
    throw std::invalid_argument("axes " + quoted + ": " + std::to_string(code.size()) + " letters" + expected);
  // Column j of `frame` is where +x_j points, in the patient's LPS basis.
  Eigen::Matrix3d frame = Eigen::Matrix3d::Zero();
  int file_axis_of[3] = {-1, -1, -1};   // anatomical axis → the file's coordinate axis on it
  double sign_of[3] = {0, 0, 0};
  for (int j = 0; j < 3; ++j) {
    const char letter = char(std::toupper(static_cast<unsigned char>(code[j])));
    Direction d;
    if (!direction_of(letter, d))
      throw std::invalid_argument("axes " + quoted + ": '" + std::string(1, code[j]) +
                                  "' is not a direction" + expected);
    if (file_axis_of[d.axis] >= 0)
      throw std::invalid_argument("axes " + quoted + ": the " + kAxisName[d.axis] +
                                  " axis appears twice" + expected);
    file_axis_of[d.axis] = j;
    sign_of[d.axis] = d.sign;
    frame(d.axis, j) = d.sign;
  }
  // A signed permutation: determinant ±1. −1 means the file's coordinates hold a mirror image of
  // the patient, which no rotation (nor a Similarity) maps onto a true one.
  if (frame.determinant() < 0)
    throw std::invalid_argument("axes " + quoted +
                                ": a left-handed (mirrored) patient frame; a rotation cannot map it onto a "
                                "true one (right-handed codes: LPS, RAS, LAI, RPI, LSA, ...): mirror the "
                                "surface first");
  AnatomicalAxes axes;
  // +x_j points toward sign × (anatomical direction): the anatomical direction is sign × e_j.
  axes.left = Eigen::Vector3d::Zero();
  axes.left[file_axis_of[0]] = sign_of[0];
  axes.superior = Eigen::Vector3d::Zero();
  axes.superior[file_axis_of[2]] = sign_of[2];
  return axes;
}

}  // namespace phrenic::registration
