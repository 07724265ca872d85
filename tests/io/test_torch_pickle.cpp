// The legacy torch.save reader on files written here byte by byte (the layout of
// torch/serialization.py's legacy path, pickle protocol 2), on damaged copies of them, and on
// the ESPNetv2 Cityscapes files in ../shared.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>

#include "semfuse/core/error.hpp"
#include "semfuse/io/torch_pickle.hpp"
#include "test_utils/test_utils.hpp"

namespace semfuse::io {
namespace {

namespace fs = std::filesystem;
using Bytes = std::vector<unsigned char>;

/// Writes pickle opcodes (protocol 2) the way Python's pickler does for a state dict.
struct Pickle {
  Bytes b;
  Pickle& op(unsigned char c) { b.push_back(c); return *this; }
  Pickle& raw(const std::string& s) { b.insert(b.end(), s.begin(), s.end()); return *this; }
  Pickle& u32(std::uint32_t v) { for (int i = 0; i < 4; ++i) b.push_back(static_cast<unsigned char>(v >> (8 * i))); return *this; }
  Pickle& str(const std::string& s) { op('X').u32(static_cast<std::uint32_t>(s.size())); return raw(s); }
  Pickle& i1(int v) { return op('K').op(static_cast<unsigned char>(v)); }
  Pickle& global(const std::string& m, const std::string& n) { return op('c').raw(m + "\n" + n + "\n"); }
  Pickle& ints(const std::vector<int>& v) {
    op('(');
    for (int x : v) i1(x);
    return op('t');
  }
  Pickle& proto() { return op(0x80).op(2); }
};

/// One tensor entry: name -> _rebuild_tensor_v2(storage(key, type, numel), offset, size, stride, False, OrderedDict()).
void tensorEntry(Pickle& p, const std::string& name, const std::string& type, const std::string& key, int numel, int offset,
                 const std::vector<int>& size, const std::vector<int>& stride) {
  p.str(name).global("torch._utils", "_rebuild_tensor_v2").op('(');
  p.op('(').str("storage").global("torch", type).str(key).str("cpu").i1(numel).op('N').op('t').op('Q');
  p.i1(offset).ints(size).ints(stride).op(0x89).global("collections", "OrderedDict").op(')').op('R').op('t').op('R');
}

void int64le(Bytes& b, std::int64_t v) {
  for (int i = 0; i < 8; ++i) b.push_back(static_cast<unsigned char>(static_cast<std::uint64_t>(v) >> (8 * i)));
}

/// A state dict with "a": 2x3 floats 0..5, "t": its transpose (a strided view of the same
/// storage), "n": an int64 scalar 7.
Bytes sampleFile() {
  Pickle p;
  p.proto().op(0x8a).op(10).raw(std::string("\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8\x50\x19", 10)).op('.');  // magic
  p.proto().op('M').op(0xe9).op(0x03).op('.');                                                        // 1001
  p.proto().op('}').op('(').str("little_endian").op(0x88).op('u').op('.');                           // sys info
  p.proto().global("collections", "OrderedDict").op(')').op('R').op('(');
  tensorEntry(p, "a", "FloatStorage", "k0", 6, 0, {2, 3}, {3, 1});
  tensorEntry(p, "t", "FloatStorage", "k0", 6, 0, {3, 2}, {1, 3});
  tensorEntry(p, "n", "LongStorage", "k1", 1, 0, {}, {});
  p.op('u').op('.');
  p.proto().op(']').op('(').str("k0").str("k1").op('e').op('.');  // storage keys
  int64le(p.b, 6);
  for (int i = 0; i < 6; ++i) {
    const float f = static_cast<float>(i);
    unsigned char c[4];
    std::memcpy(c, &f, 4);
    p.b.insert(p.b.end(), c, c + 4);
  }
  int64le(p.b, 1);
  int64le(p.b, 7);
  return p.b;
}

TEST(TorchPickle, ReadsTensorsByNameWithShapesAndStridedViewsInRowMajorOrder) {
  const StateDict sd = parseLegacyTorchStateDict(sampleFile(), "sample.pth");
  ASSERT_EQ(sd.tensors.size(), 3u);
  const StoredTensor* a = sd.find("a");
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->shapeString(), "2x3");
  EXPECT_EQ(a->toFloats(), (std::vector<float>{0, 1, 2, 3, 4, 5}));
  const StoredTensor* t = sd.find("t");
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->shapeString(), "3x2");
  EXPECT_EQ(t->toFloats(), (std::vector<float>{0, 3, 1, 4, 2, 5}));  // the transpose
  const StoredTensor* n = sd.find("n");
  ASSERT_NE(n, nullptr);
  EXPECT_EQ(n->dtype, TorchDType::kInt64);
  EXPECT_EQ(n->shapeString(), "scalar");
  std::int64_t v;
  std::memcpy(&v, n->bytes.data(), 8);
  EXPECT_EQ(v, 7);
  EXPECT_THROW(n->toFloats(), std::invalid_argument);
  EXPECT_EQ(sd.find("missing"), nullptr);
}

std::string errorOf(const Bytes& b) {
  try {
    parseLegacyTorchStateDict(b, "bad.pth");
  } catch (const core::FileError& e) {
    return e.what();
  }
  return "no error";
}

TEST(TorchPickle, DamagedFilesAreErrorsNamingTheFileAndWhere) {
  const Bytes good = sampleFile();
  // Truncated anywhere: in the pickles, in the storage data.
  for (std::size_t n : {std::size_t{5}, std::size_t{60}, good.size() / 2, good.size() - 30, good.size() - 1}) {
    const std::string e = errorOf(Bytes(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(n)));
    EXPECT_NE(e.find("bad.pth"), std::string::npos) << n;
    EXPECT_NE(e.find("truncated"), std::string::npos) << n << ": " << e;
  }
  Bytes extra = good;
  extra.push_back(0);
  EXPECT_NE(errorOf(extra).find("1 bytes after the last storage"), std::string::npos);
  Bytes zip = good;
  zip[0] = 'P', zip[1] = 'K', zip[2] = 3, zip[3] = 4;
  EXPECT_NE(errorOf(zip).find("zip-format"), std::string::npos);
  Bytes opcode = good;
  opcode[0] = 0xff;
  EXPECT_NE(errorOf(opcode).find("byte 0: pickle opcode 0xff"), std::string::npos);
  // The storage's recorded element count disagrees with its tensors' (6 -> 5).
  Bytes count = good;
  const std::size_t data_at = good.size() - (8 + 24 + 8 + 8);
  count[data_at] = 5;
  EXPECT_NE(errorOf(count).find("storage k0 holds 5 elements, its tensors say 6"), std::string::npos) << errorOf(count);
}

TEST(TorchPickle, AViewOutsideItsStorageIsAnError) {
  Pickle p;
  p.proto().op(0x8a).op(10).raw(std::string("\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8\x50\x19", 10)).op('.');
  p.proto().op('M').op(0xe9).op(0x03).op('.');
  p.proto().op('}').op('.');
  p.proto().global("collections", "OrderedDict").op(')').op('R').op('(');
  tensorEntry(p, "w", "FloatStorage", "k0", 4, 2, {2, 2}, {2, 1});  // elements 2..5 of 4
  p.op('u').op('.');
  p.proto().op(']').op('(').str("k0").op('e').op('.');
  int64le(p.b, 4);
  p.b.insert(p.b.end(), 16, 0);
  EXPECT_NE(errorOf(p.b).find("tensor 'w': its view lies outside its storage"), std::string::npos) << errorOf(p.b);
}

TEST(TorchPickle, EveryEspNetV2CityscapesFileHas526Tensors) {
  const auto data = test::sharedDataDir();
  const fs::path dir = data ? data->parent_path() / "models" / "espnetv2_cityscapes" : fs::path();
  if (!data || !fs::is_directory(dir)) SEMFUSE_SKIP_WITHOUT_SHARED("../shared/models/espnetv2_cityscapes");
  for (const char* s : {"0.5_city_1024x512", "1.0_city_1024x512", "1.0_city_512x256", "1.5_city_1024x512", "2.0_city_1024x512"}) {
    const StateDict sd = readLegacyTorchStateDict(dir / (std::string("espnetv2_s_") + s + ".pth"));
    EXPECT_EQ(sd.tensors.size(), 526u) << s;
    ASSERT_NE(sd.find("bu_br_l3.0.weight"), nullptr) << s;
    EXPECT_EQ(sd.find("bu_br_l3.0.weight")->shapeString(), "48") << s;
  }
}

}  // namespace
}  // namespace semfuse::io
