// CURVE key files. A key file holds Z85 text (40 characters per key), either in ZeroMQ's
// certificate layout (as `mocap keygen` and czmq's zcert write it):
//     curve
//         public-key = "<40 chars>"
//         secret-key = "<40 chars>"       (secret certificates only)
// or as a bare line of 40 characters. Lines starting with '#' are comments.
#pragma once

#include <string>

namespace mocap {

struct CurveKeyPair {
  std::string public_key;  // Z85, 40 characters
  std::string secret_key;  // Z85, 40 characters
};

// True when the library was built with CURVE support (libsodium).
bool CurveAvailable();

// A fresh key pair; throws std::runtime_error when CURVE is unavailable.
CurveKeyPair GenerateCurveKeyPair();

// The public key of a public or secret certificate file. A secret file without a public-key
// line gets its public key derived. Throws InputError naming the file and line.
std::string ReadCurvePublicKey(const std::string& path);
// Both keys of a secret certificate file (public derived when absent).
CurveKeyPair ReadCurveSecretKey(const std::string& path);

// Writes `base`.pub (public certificate) and `base`.secret (both keys, mode 0600).
// Throws InputError naming the file when it cannot.
void WriteCurveKeyFiles(const std::string& base, const CurveKeyPair& keys);

}  // namespace mocap
