#include "service/clients/cpp/curve_keys.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>

#include "ik/input_error.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

std::string TempBase(const std::string& name) {
  static const std::string dir = test::TempDir("curve_keys");
  return dir + "/" + name;
}

TEST(CurveKeys, WrittenFilesReadBack) {
  ASSERT_TRUE(CurveAvailable());
  const CurveKeyPair keys = GenerateCurveKeyPair();
  const std::string base = TempBase("server");
  WriteCurveKeyFiles(base, keys);
  EXPECT_EQ(ReadCurvePublicKey(base + ".pub"), keys.public_key);
  EXPECT_EQ(ReadCurvePublicKey(base + ".secret"), keys.public_key);
  const CurveKeyPair back = ReadCurveSecretKey(base + ".secret");
  EXPECT_EQ(back.secret_key, keys.secret_key);
  EXPECT_EQ(back.public_key, keys.public_key);
  struct stat st;
  ASSERT_EQ(stat((base + ".secret").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0077, 0u) << "secret key file readable by others";
}

TEST(CurveKeys, BareKeyLineAndDerivedPublicKey) {
  const CurveKeyPair keys = GenerateCurveKeyPair();
  const std::string path = TempBase("bare.secret");
  std::ofstream(path) << "# a comment\n" << keys.secret_key << "\n";
  EXPECT_EQ(ReadCurveSecretKey(path).public_key, keys.public_key);
}

TEST(CurveKeys, BadFilesNameFileAndLine) {
  const std::string path = TempBase("bad.pub");
  std::ofstream(path) << "curve\n    public-key = \"too-short\"\n";
  try {
    ReadCurvePublicKey(path);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 2);
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
  }
  const std::string pub_only = TempBase("only.pub");
  WriteCurveKeyFiles(TempBase("only"), GenerateCurveKeyPair());
  EXPECT_THROW(ReadCurveSecretKey(pub_only), InputError);
  EXPECT_THROW(ReadCurvePublicKey(TempBase("missing.pub")), InputError);
}

}  // namespace
}  // namespace mocap
