#include "pipeline/files.hpp"

#include "io/atomic_write.hpp"
#include "io/json_text.hpp"

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <stdexcept>
#include <openssl/evp.h>
#include <unistd.h>

namespace phrenic::pipeline {

namespace {

std::string hex_digest(const std::string& what, const std::function<bool(EVP_MD_CTX*)>& feed) {
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int size = 0;
  const bool ok = ctx && EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr) && feed(ctx) && EVP_DigestFinal_ex(ctx, digest, &size);
  EVP_MD_CTX_free(ctx);
  if (!ok) throw std::runtime_error("cannot hash " + what);
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < size; ++i) out += {hex[digest[i] >> 4], hex[digest[i] & 15]};
  return out;
}

}  // namespace

std::string sha256_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  return hex_digest(path, [&](EVP_MD_CTX* ctx) {
    char buffer[1 << 16];
    while (in.read(buffer, sizeof buffer) || in.gcount() > 0)
      if (!EVP_DigestUpdate(ctx, buffer, size_t(in.gcount()))) return false;
    return in.eof();
  });
}

std::string sha256_text(const std::string& text) {
  return hex_digest("text", [&](EVP_MD_CTX* ctx) { return EVP_DigestUpdate(ctx, text.data(), text.size()) == 1; });
}

nlohmann::json read_json_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path.string());
  return nlohmann::json::parse(in);
}

void write_file_atomically(const std::string& path, const std::string& text) { io::write_atomically(path, text); }

void write_json_atomically(const std::string& path, const nlohmann::json& j) { io::write_atomically(path, io::json_text(j, path)); }

std::vector<std::filesystem::path> remove_stale_partials(const std::filesystem::path& folder) {
  std::vector<std::filesystem::path> removed;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(folder, error)) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] != '.' || name.find(".partial-") == std::string::npos || !entry.is_directory()) continue;
    const auto dash = name.find_last_of('-');
    char* end = nullptr;
    const long pid = std::strtol(name.c_str() + dash + 1, &end, 10);
    if (*end != '\0' || pid <= 0 || pid == ::getpid()) continue;
    if (::kill(pid_t(pid), 0) != 0 && errno == ESRCH) {
      std::filesystem::remove_all(entry.path(), error);
      removed.push_back(entry.path());
    }
  }
  return removed;
}

StagingFolder::StagingFolder(const std::filesystem::path& out_dir) : out_(out_dir) {
  std::filesystem::create_directories(out_);
  remove_stale_partials(out_);
  hidden_.path = out_ / (".partial-" + std::to_string(::getpid()));
  std::filesystem::remove_all(hidden_.path);
  std::filesystem::create_directories(hidden_.path);
}

void StagingFolder::publish(const std::vector<std::string>& names) const {
  for (const auto& name : names) {
    std::filesystem::remove_all(out_ / name);
    if (std::filesystem::exists(hidden_.path / name)) std::filesystem::rename(hidden_.path / name, out_ / name);
  }
}

}  // namespace phrenic::pipeline
