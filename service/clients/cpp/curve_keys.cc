#include "service/clients/cpp/curve_keys.h"

#include <sys/stat.h>
#include <zmq.h>

#include <cstdint>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "ik/input_error.h"

namespace mocap {
namespace {

constexpr size_t kZ85KeyLength = 40;

bool ValidZ85Key(const std::string& key) {
  if (key.size() != kZ85KeyLength) return false;
  uint8_t raw[32];
  return zmq_z85_decode(raw, key.c_str()) != nullptr;
}

std::string Trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  const size_t b = s.find_last_not_of(" \t\r");
  return s.substr(a, b - a + 1);
}

struct ParsedKeys {
  std::string public_key, secret_key, bare_key;
  int public_line = 0, secret_line = 0, bare_line = 0;
};

ParsedKeys ParseKeyFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open CURVE key file");
  ParsedKeys keys;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    const std::string t = Trim(line);
    if (t.empty()) continue;
    // Z85 uses '#' and '=' too: a bare key line is recognised before comments and assignments.
    if (t.size() == kZ85KeyLength && ValidZ85Key(t)) {
      keys.bare_key = t;
      keys.bare_line = n;
      continue;
    }
    if (t[0] == '#') continue;
    const size_t eq = t.find('=');
    if (eq != std::string::npos) {
      const std::string name = Trim(t.substr(0, eq));
      std::string value = Trim(t.substr(eq + 1));
      if (value.size() >= 2 && value.front() == '"' && value.back() == '"')
        value = value.substr(1, value.size() - 2);
      if (name != "public-key" && name != "secret-key") continue;  // zcert metadata
      if (!ValidZ85Key(value)) throw InputError(path, n, name + " is not a 40-character Z85 key");
      if (name == "public-key") {
        keys.public_key = value;
        keys.public_line = n;
      } else {
        keys.secret_key = value;
        keys.secret_line = n;
      }
    }
    // Other lines ("metadata", "curve") are zcert section headers.
  }
  return keys;
}

std::string DerivePublic(const std::string& secret) {
  char pub[kZ85KeyLength + 1];
  if (zmq_curve_public(pub, secret.c_str()) != 0)
    throw std::runtime_error("CURVE is not available in this libzmq");
  return pub;
}

}  // namespace

bool CurveAvailable() { return zmq_has("curve") != 0; }

CurveKeyPair GenerateCurveKeyPair() {
  char pub[kZ85KeyLength + 1], sec[kZ85KeyLength + 1];
  if (zmq_curve_keypair(pub, sec) != 0)
    throw std::runtime_error("CURVE is not available in this libzmq");
  return {pub, sec};
}

std::string ReadCurvePublicKey(const std::string& path) {
  const ParsedKeys keys = ParseKeyFile(path);
  if (!keys.public_key.empty()) return keys.public_key;
  if (!keys.secret_key.empty()) return DerivePublic(keys.secret_key);
  if (!keys.bare_key.empty()) return keys.bare_key;
  throw InputError(path,
                   "no CURVE key found (expected public-key = \"...\" or a 40-character Z85 line)");
}

CurveKeyPair ReadCurveSecretKey(const std::string& path) {
  const ParsedKeys keys = ParseKeyFile(path);
  std::string secret = !keys.secret_key.empty() ? keys.secret_key : keys.bare_key;
  if (secret.empty())
    throw InputError(path, "no CURVE secret key found (expected secret-key = \"...\")");
  const std::string derived = DerivePublic(secret);
  if (!keys.public_key.empty() && keys.public_key != derived)
    throw InputError(path, keys.public_line, "public-key does not belong to secret-key");
  return {derived, secret};
}

void WriteCurveKeyFiles(const std::string& base, const CurveKeyPair& keys) {
  const std::string header =
      "#   ZeroMQ CURVE certificate written by mocap keygen.\n"
      "#   The .pub file may be shared; keep the .secret file private.\n"
      "metadata\ncurve\n";
  {
    std::ofstream out(base + ".pub");
    out << header << "    public-key = \"" << keys.public_key << "\"\n";
    if (!out) throw InputError(base + ".pub", "cannot write");
  }
  const std::string secret_path = base + ".secret";
  {
    std::ofstream out(secret_path);
    if (!out) throw InputError(secret_path, "cannot write");
    chmod(secret_path.c_str(), S_IRUSR | S_IWUSR);
    out << header << "    public-key = \"" << keys.public_key << "\"\n"
        << "    secret-key = \"" << keys.secret_key << "\"\n";
    if (!out) throw InputError(secret_path, "cannot write");
  }
}

}  // namespace mocap
