// assimp behind io/assimp_reader.hpp: a scene becomes one Surface (see the header for what is
// kept and how meshes are placed). The only translation unit that includes assimp.
#include "io/assimp_reader.hpp"

#include <assimp/importerdesc.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <Eigen/Core>
#include <assimp/Importer.hpp>
#include <cmath>
#include <cstring>
#include <locale>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/errors.hpp"

#ifdef PHRENIC_SANITIZE
// The checked build's LeakSanitizer ignores leaks inside Debian's assimp 5.2.5, which leaks on some
// malformed ASCII STL and glTF files it refuses (fuzz/regressions/surface_stl/assimp-leak.stl,
// surface_gltf/assimp-leak.gltf): its own allocations, freed by no path of its error handling.
// Here, where assimp is used, so that every program that links it has the rule.
extern "C" const char* __lsan_default_suppressions() { return "leak:libassimp.so\n"; }
#endif

namespace phrenic::io::detail {

namespace {

struct FormatInfo {
  const char* label;     // for messages
  const char* importer;  // part of the aiImporterDesc name of the importer that must read it
};

FormatInfo format_info(const std::string& format) {
  if (format == "stl") return {"STL", "Stereolithography"};
  if (format == "gltf") return {"glTF", "glTF"};
  if (format == "obj") return {"OBJ", "Wavefront"};
  if (format == "ply") return {"PLY", "Stanford Polygon"};
  if (format == "off") return {"OFF", "OFF"};
  throw std::invalid_argument("read_with_assimp: unknown format '" + format + "'");
}

Eigen::Matrix4d to_eigen(const aiMatrix4x4& m) {
  Eigen::Matrix4d t;
  t << m.a1, m.a2, m.a3, m.a4,  //
      m.b1, m.b2, m.b3, m.b4,   //
      m.c1, m.c2, m.c3, m.c4,   //
      m.d1, m.d2, m.d3, m.d4;
  return t;
}

struct Instance {
  unsigned mesh = 0;
  Eigen::Matrix4d transform = Eigen::Matrix4d::Identity();
};

// Depth first, a node's meshes before its children's.
void collect_instances(const aiNode* node, const Eigen::Matrix4d& parent,
                       std::vector<Instance>& out, int depth, const std::string& path) {
  if (node == nullptr) return;
  if (depth > 10000) throw InputError(path + ": the scene graph is more than 10000 nodes deep");
  const Eigen::Matrix4d transform = parent * to_eigen(node->mTransformation);
  for (unsigned i = 0; i < node->mNumMeshes; ++i) out.push_back({node->mMeshes[i], transform});
  for (unsigned i = 0; i < node->mNumChildren; ++i) {
    collect_instances(node->mChildren[i], transform, out, depth + 1, path);
  }
}

std::string number_text(double value) {
  std::ostringstream out;
  out.imbue(std::locale::classic());
  out.precision(9);
  out << value;
  return out.str();
}

}  // namespace

AssimpRead read_with_assimp(const std::string& path, const std::string& format) {
  const FormatInfo info = format_info(format);
  Assimp::Importer importer;
  // No post-processing at import: nothing joined, dropped, generated or sorted.
  const aiScene* scene = importer.ReadFile(path, 0);
  if (scene == nullptr) {
    throw InputError(path + ": cannot be read as " + info.label +
                     " (assimp: " + importer.GetErrorString() + ")");
  }
  // assimp picks the importer by extension, but falls back to sniffing the content of every
  // format it knows: make sure the scene comes from the importer of the format asked for.
  const int used = importer.GetPropertyInteger("importerIndex", -1);
  const aiImporterDesc* desc = used >= 0 ? importer.GetImporterInfo(used) : nullptr;
  if (desc == nullptr || std::strstr(desc->mName, info.importer) == nullptr) {
    throw InputError(path + ": not a " + info.label + " file (assimp read it as " +
                     (desc != nullptr ? std::string(desc->mName) : std::string("unknown")) + ")");
  }

  AssimpRead result;
  // Faces with more than 3 vertices, counted before aiProcess_Triangulate splits them.
  std::size_t polygons = 0;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) polygons += mesh->mFaces[f].mNumIndices > 3;
  }
  if (polygons > 0) {
    scene = importer.ApplyPostProcessing(aiProcess_Triangulate);
    if (scene == nullptr) {
      throw InputError(path + ": splitting " + std::to_string(polygons) +
                       " polygons into triangles failed (assimp: " + importer.GetErrorString() +
                       ")");
    }
    result.notes.push_back(std::to_string(polygons) + " polygons split into triangles");
  }

  std::vector<Instance> instances;
  collect_instances(scene->mRootNode, Eigen::Matrix4d::Identity(), instances, 0, path);
  std::vector<bool> placed(scene->mNumMeshes, false);
  for (const Instance& instance : instances) {
    if (instance.mesh >= scene->mNumMeshes) {
      throw InputError(path + ": a node refers to mesh " + std::to_string(instance.mesh) +
                       " but the scene has " + std::to_string(scene->mNumMeshes) + " meshes");
    }
    placed[instance.mesh] = true;
  }
  std::size_t unplaced = 0;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    if (!placed[m]) {
      instances.push_back({m, Eigen::Matrix4d::Identity()});
      ++unplaced;
    }
  }
  if (unplaced > 0) {
    result.notes.push_back(std::to_string(unplaced) +
                           " meshes not placed by any node, added untransformed");
  }

  Surface& surface = result.surface;
  std::map<std::string, int> name_uses;
  std::size_t transformed = 0, degenerate = 0;
  for (const Instance& instance : instances) {
    const aiMesh* mesh = scene->mMeshes[instance.mesh];
    const bool identity = instance.transform == Eigen::Matrix4d::Identity();
    if (!identity) ++transformed;
    const int base = static_cast<int>(surface.vertices.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D& p = mesh->mVertices[v];
      Eigen::Vector3d x(p.x, p.y, p.z);
      if (!identity) {
        const Eigen::Vector4d h = instance.transform * Eigen::Vector4d(x.x(), x.y(), x.z(), 1.0);
        x = h.head<3>() / h[3];
      }
      if (!x.allFinite()) {
        std::string where =
            "vertex " + std::to_string(v) + " of mesh " + std::to_string(instance.mesh);
        if (format == "stl") {
          where = "facet " + std::to_string(v / 3) + " vertex " + std::to_string(v % 3);
          if (scene->mNumMeshes > 1) where += " of solid " + std::to_string(instance.mesh);
        }
        throw InputError(path + ": " + where + " has a non-finite coordinate (" + number_text(p.x) +
                         ", " + number_text(p.y) + ", " + number_text(p.z) + ")" +
                         (identity ? "" : " after its node transform"));
      }
      surface.vertices.push_back(x);
    }
    int region = -1;
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      for (unsigned k = 0; k < face.mNumIndices; ++k) {
        if (face.mIndices[k] >= mesh->mNumVertices) {
          throw InputError(path + ": face " + std::to_string(f) + " of mesh " +
                           std::to_string(instance.mesh) + " refers to vertex " +
                           std::to_string(face.mIndices[k]) + " but the mesh has " +
                           std::to_string(mesh->mNumVertices) + " vertices");
        }
      }
      const auto at = [&](unsigned k) { return base + static_cast<int>(face.mIndices[k]); };
      if (face.mNumIndices == 3) {
        if (region < 0) {
          std::string name = mesh->mName.length > 0 ? std::string(mesh->mName.C_Str())
                                                    : "mesh " + std::to_string(instance.mesh);
          const int uses = ++name_uses[name];
          if (uses > 1) name += " #" + std::to_string(uses);
          region = static_cast<int>(surface.region_names.size());
          surface.region_names.push_back(name);
        }
        surface.triangles.push_back({at(0), at(1), at(2)});
        surface.triangle_region.push_back(region);
      } else if (face.mNumIndices == 2) {
        surface.lines.push_back({at(0), at(1)});
      } else if (face.mNumIndices == 1) {
        ++result.points;
      } else if (face.mNumIndices == 0) {
        ++degenerate;
      } else {
        throw InputError(path + ": face " + std::to_string(f) + " of mesh " +
                         std::to_string(instance.mesh) + " still has " +
                         std::to_string(face.mNumIndices) + " vertices after triangulation");
      }
    }
  }
  if (transformed > 0) {
    result.notes.push_back("node transforms applied to " + std::to_string(transformed) + " of " +
                           std::to_string(instances.size()) + " mesh instances");
  }
  if (result.points > 0) {
    result.notes.push_back(std::to_string(result.points) +
                           " point primitives ignored (their vertices are kept)");
  }
  if (degenerate > 0) {
    result.notes.push_back(std::to_string(degenerate) + " faces without vertices ignored");
  }
  return result;
}

}  // namespace phrenic::io::detail
