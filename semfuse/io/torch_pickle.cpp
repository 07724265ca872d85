// A pickle virtual machine for exactly what a legacy torch.save of a state dict holds
// (Python's pickle protocol 2, as torch.save writes it by default). The opcodes are those of
// Python's pickletools documentation; the torch-specific parts (persistent ids of storages,
// _rebuild_tensor_v2, the raw storage section) follow torch/serialization.py's legacy path.
#include "semfuse/io/torch_pickle.hpp"

#include <cstring>
#include <map>
#include <memory>
#include <stdexcept>
#include <variant>

#include "semfuse/core/error.hpp"
#include "semfuse/io/file_util.hpp"

namespace semfuse::io {
namespace {

namespace fs = std::filesystem;

struct Value;
using ValuePtr = std::shared_ptr<Value>;
struct Global { std::string module, name; };
struct Storage { std::string key; TorchDType dtype; std::int64_t numel; };
/// A tensor view of a storage, before the storages' data are read.
struct TensorRef { std::shared_ptr<Storage> storage; std::int64_t offset; std::vector<std::int64_t> size, stride; };
struct Mark {};
using List = std::vector<ValuePtr>;
using Dict = std::vector<std::pair<ValuePtr, ValuePtr>>;
struct Value {
  std::variant<std::monostate, bool, std::int64_t, double, std::string, List, Dict, Global, std::shared_ptr<Storage>, TensorRef, Mark> v;
  bool tuple = false;  // a List that is a tuple (only matters for messages)
};

ValuePtr make(decltype(Value::v) v) { auto p = std::make_shared<Value>(); p->v = std::move(v); return p; }

bool storageDType(const std::string& name, TorchDType& out) {
  static const std::map<std::string, TorchDType> kTypes = {
      {"FloatStorage", TorchDType::kFloat32}, {"DoubleStorage", TorchDType::kFloat64}, {"HalfStorage", TorchDType::kFloat16},
      {"LongStorage", TorchDType::kInt64},    {"IntStorage", TorchDType::kInt32},      {"ShortStorage", TorchDType::kInt16},
      {"CharStorage", TorchDType::kInt8},     {"ByteStorage", TorchDType::kUInt8},     {"BoolStorage", TorchDType::kBool}};
  const auto it = kTypes.find(name);
  if (it == kTypes.end()) return false;
  out = it->second;
  return true;
}

/// Reads one pickle from `bytes` at `pos` (advanced past its STOP).
class Unpickler {
 public:
  using Storages = std::map<std::string, std::shared_ptr<Storage>>;
  Unpickler(const std::vector<unsigned char>& bytes, std::size_t& pos, const fs::path& file, Storages& storages)
      : b_(bytes), pos_(pos), file_(file), storages_(storages) {}

  ValuePtr load() {
    while (true) {
      const std::size_t at = pos_;
      const unsigned char op = u8();
      if (op == '.') {
        if (stack_.size() != 1) fail(at, "STOP with " + std::to_string(stack_.size()) + " values on the stack");
        return stack_.back();
      }
      step(op, at);
    }
  }

 private:
  [[noreturn]] void fail(std::size_t at, const std::string& what) const {
    throw core::FileError(file_, "byte " + std::to_string(at) + ": " + what);
  }
  void need(std::size_t n) const {
    if (b_.size() - pos_ < n) fail(pos_, "truncated (" + std::to_string(n) + " bytes needed, " + std::to_string(b_.size() - pos_) + " left)");
  }
  unsigned char u8() { need(1); return b_[pos_++]; }
  std::uint64_t le(std::size_t n) {
    need(n);
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < n; ++i) v |= static_cast<std::uint64_t>(b_[pos_ + i]) << (8 * i);
    pos_ += n;
    return v;
  }
  std::string str(std::size_t n) { need(n); std::string s(reinterpret_cast<const char*>(&b_[pos_]), n); pos_ += n; return s; }
  std::string line() {
    std::size_t end = pos_;
    while (end < b_.size() && b_[end] != '\n') ++end;
    if (end == b_.size()) fail(pos_, "truncated (a GLOBAL name without its newline)");
    std::string s(reinterpret_cast<const char*>(&b_[pos_]), end - pos_);
    pos_ = end + 1;
    return s;
  }
  ValuePtr pop(std::size_t at) {
    if (stack_.empty() || std::holds_alternative<Mark>(stack_.back()->v)) fail(at, "stack underflow");
    ValuePtr v = stack_.back();
    stack_.pop_back();
    return v;
  }
  ValuePtr& top(std::size_t at) {
    if (stack_.empty()) fail(at, "stack underflow");
    return stack_.back();
  }
  /// The values above the topmost MARK, which is removed.
  List popToMark(std::size_t at) {
    std::size_t m = stack_.size();
    while (m > 0 && !std::holds_alternative<Mark>(stack_[m - 1]->v)) --m;
    if (m == 0) fail(at, "no MARK on the stack");
    List items(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m - 1);
    return items;
  }
  void push(ValuePtr v) { stack_.push_back(std::move(v)); }
  void pushTuple(List items) { auto v = make(std::move(items)); v->tuple = true; push(v); }
  void memoPut(std::uint64_t key, std::size_t at) { memo_[key] = top(at); }
  void memoGet(std::uint64_t key, std::size_t at) {
    const auto it = memo_.find(key);
    if (it == memo_.end()) fail(at, "memo key " + std::to_string(key) + " never stored");
    push(it->second);
  }
  void setItems(List items, std::size_t at) {
    if (items.size() % 2) fail(at, "SETITEMS with an odd number of values");
    Dict* d = std::get_if<Dict>(&top(at)->v);
    if (!d) fail(at, "SETITEM(S) on a value that is not a dict");
    for (std::size_t i = 0; i < items.size(); i += 2) d->emplace_back(items[i], items[i + 1]);
  }
  void appendItems(List items, std::size_t at) {
    List* l = std::get_if<List>(&top(at)->v);
    if (!l) fail(at, "APPEND(S) on a value that is not a list");
    l->insert(l->end(), items.begin(), items.end());
  }

  void step(unsigned char op, std::size_t at);
  ValuePtr reduce(const Global& g, const List& args, std::size_t at);
  ValuePtr persistent(const ValuePtr& pid, std::size_t at);

  const std::vector<unsigned char>& b_;
  std::size_t& pos_;
  const fs::path& file_;
  Storages& storages_;
  List stack_;
  std::map<std::uint64_t, ValuePtr> memo_;
};

std::int64_t asInt(const ValuePtr& v, const char* what, const fs::path& file, std::size_t at) {
  if (const auto* i = std::get_if<std::int64_t>(&v->v)) return *i;
  throw core::FileError(file, "byte " + std::to_string(at) + ": " + what + " is not an integer");
}

std::vector<std::int64_t> asInts(const ValuePtr& v, const char* what, const fs::path& file, std::size_t at) {
  const auto* l = std::get_if<List>(&v->v);
  if (!l) throw core::FileError(file, "byte " + std::to_string(at) + ": " + what + " is not a tuple");
  std::vector<std::int64_t> out;
  for (const auto& e : *l) out.push_back(asInt(e, what, file, at));
  return out;
}

void Unpickler::step(unsigned char op, std::size_t at) {
  switch (op) {
    case 0x80: u8(); return;                       // PROTO
    case 0x95: le(8); return;                      // FRAME
    case '(': push(make(Mark{})); return;          // MARK
    case '}': push(make(Dict{})); return;          // EMPTY_DICT
    case ']': push(make(List{})); return;          // EMPTY_LIST
    case ')': pushTuple({}); return;               // EMPTY_TUPLE
    case 'N': push(make(std::monostate{})); return;
    case 0x88: push(make(true)); return;           // NEWTRUE
    case 0x89: push(make(false)); return;          // NEWFALSE
    case 'J': push(make(static_cast<std::int64_t>(static_cast<std::int32_t>(le(4))))); return;  // BININT
    case 'K': push(make(static_cast<std::int64_t>(le(1)))); return;                            // BININT1
    case 'M': push(make(static_cast<std::int64_t>(le(2)))); return;                            // BININT2
    case 0x8a: {                                                                               // LONG1
      const std::size_t n = u8();
      need(n);
      if (n > 8) {  // only the magic number is this long: keep its low 64 bits
        std::int64_t v = static_cast<std::int64_t>(le(8));
        pos_ += n - 8;
        push(make(v));
        return;
      }
      std::uint64_t v = n ? le(n) : 0;
      if (n > 0 && n < 8 && (v >> (8 * n - 1)) & 1) v |= ~0ULL << (8 * n);  // sign-extend
      push(make(static_cast<std::int64_t>(v)));
      return;
    }
    case 'G': {                                                                                // BINFLOAT, big-endian
      need(8);
      std::uint64_t bits = 0;
      for (int i = 0; i < 8; ++i) bits = (bits << 8) | b_[pos_ + i];
      pos_ += 8;
      double d;
      std::memcpy(&d, &bits, 8);
      push(make(d));
      return;
    }
    case 'X': push(make(str(le(4)))); return;      // BINUNICODE
    case 0x8c: push(make(str(u8()))); return;      // SHORT_BINUNICODE
    case 0x8d: push(make(str(le(8)))); return;     // BINUNICODE8
    case 'T': push(make(str(le(4)))); return;      // BINSTRING
    case 'U': push(make(str(u8()))); return;       // SHORT_BINSTRING
    case 'B': push(make(str(le(4)))); return;      // BINBYTES
    case 'C': push(make(str(u8()))); return;       // SHORT_BINBYTES
    case 't': pushTuple(popToMark(at)); return;    // TUPLE
    case 'l': push(make(popToMark(at))); return;   // LIST
    case 0x85: { List l{pop(at)}; pushTuple(std::move(l)); return; }  // TUPLE1
    case 0x86: { auto b = pop(at); auto a = pop(at); pushTuple({a, b}); return; }
    case 0x87: { auto c = pop(at); auto b = pop(at); auto a = pop(at); pushTuple({a, b, c}); return; }
    case 'q': memoPut(le(1), at); return;          // BINPUT
    case 'r': memoPut(le(4), at); return;          // LONG_BINPUT
    case 0x94: memoPut(memo_.size(), at); return;  // MEMOIZE
    case 'h': memoGet(le(1), at); return;          // BINGET
    case 'j': memoGet(le(4), at); return;          // LONG_BINGET
    case 'c': { std::string m = line(); std::string n = line(); push(make(Global{m, n})); return; }  // GLOBAL
    case 0x93: {                                                                                    // STACK_GLOBAL
      auto n = pop(at), m = pop(at);
      const auto *ms = std::get_if<std::string>(&m->v), *ns = std::get_if<std::string>(&n->v);
      if (!ms || !ns) fail(at, "STACK_GLOBAL without two names");
      push(make(Global{*ms, *ns}));
      return;
    }
    case 'R': case 0x81: {                         // REDUCE, NEWOBJ
      auto args = pop(at);
      auto callable = pop(at);
      const auto* g = std::get_if<Global>(&callable->v);
      const auto* a = std::get_if<List>(&args->v);
      if (!g || !a) fail(at, "REDUCE of something that is not a global with an argument tuple");
      push(reduce(*g, *a, at));
      return;
    }
    case 'Q': push(persistent(pop(at), at)); return;  // BINPERSID
    case 's': { auto v = pop(at), k = pop(at); setItems({k, v}, at); return; }
    case 'u': setItems(popToMark(at), at); return;
    case 'a': { auto v = pop(at); appendItems({v}, at); return; }
    case 'e': appendItems(popToMark(at), at); return;
    case 'b': pop(at); top(at); return;            // BUILD: a state dict's _metadata, not needed
    case '0': pop(at); return;                     // POP
    case '2': push(top(at)); return;               // DUP
    default: {
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02x", op);
      fail(at, std::string("pickle opcode ") + hex + " is not one a state dict uses");
    }
  }
}

ValuePtr Unpickler::reduce(const Global& g, const List& args, std::size_t at) {
  const std::string name = g.module + "." + g.name;
  if (name == "collections.OrderedDict") return make(Dict{});
  if (name == "torch._utils._rebuild_tensor_v2" || name == "torch._utils._rebuild_tensor") {
    if (args.size() < 4) fail(at, name + " with " + std::to_string(args.size()) + " arguments, not >= 4");
    auto* s = std::get_if<std::shared_ptr<Storage>>(&args[0]->v);
    if (!s) fail(at, name + ": the first argument is not a storage");
    TensorRef t{*s, asInt(args[1], "the storage offset", file_, at), asInts(args[2], "the size", file_, at),
                asInts(args[3], "the stride", file_, at)};
    if (t.size.size() != t.stride.size()) fail(at, name + ": size and stride of different lengths");
    return make(std::move(t));
  }
  if (name == "torch._utils._rebuild_parameter") {
    if (args.empty() || !std::holds_alternative<TensorRef>(args[0]->v)) fail(at, name + ": the first argument is not a tensor");
    return args[0];
  }
  fail(at, "calls '" + name + "', which is not part of a state dict");
}

ValuePtr Unpickler::persistent(const ValuePtr& pid, std::size_t at) {
  const auto* l = std::get_if<List>(&pid->v);
  if (!l || l->size() < 5) fail(at, "a persistent id that is not ('storage', type, key, location, size)");
  const auto* tag = std::get_if<std::string>(&(*l)[0]->v);
  const auto* type = std::get_if<Global>(&(*l)[1]->v);
  const auto* key = std::get_if<std::string>(&(*l)[2]->v);
  if (!tag || *tag != "storage" || !type || !key) fail(at, "a persistent id that is not ('storage', type, key, location, size)");
  TorchDType dtype;
  if (type->module != "torch" || !storageDType(type->name, dtype)) fail(at, "storage type " + type->module + "." + type->name + " not known");
  const std::int64_t numel = asInt((*l)[4], "the storage size", file_, at);
  if (numel < 0) fail(at, "negative storage size");
  // The same storage appears once per tensor viewing it: share one record per key.
  auto& slot = storages_[*key];
  if (!slot) slot = std::make_shared<Storage>(Storage{*key, dtype, numel});
  if (slot->dtype != dtype || slot->numel != numel) fail(at, "storage " + *key + " seen with two types or sizes");
  return make(slot);
}

/// The low 64 bits of torch's legacy magic number 0x1950a86a20f9469cfc6c.
constexpr std::int64_t kLegacyMagicLow64 = static_cast<std::int64_t>(0xa86a20f9469cfc6cULL);

/// Copies a strided view of a storage's data into row-major order.
void gather(const unsigned char* data, std::size_t elem, const TensorRef& t, std::vector<unsigned char>& out) {
  const std::size_t dims = t.size.size();
  std::int64_t numel = 1;
  for (auto s : t.size) numel *= s;
  out.resize(static_cast<std::size_t>(numel) * elem);
  if (numel == 0) return;
  bool contiguous = true;
  for (std::int64_t d = static_cast<std::int64_t>(dims) - 1, expect = 1; d >= 0; --d) {
    if (t.size[d] != 1 && t.stride[d] != expect) contiguous = false;
    expect *= t.size[d];
  }
  if (contiguous) {
    std::memcpy(out.data(), data + static_cast<std::size_t>(t.offset) * elem, out.size());
    return;
  }
  std::vector<std::int64_t> idx(dims, 0);
  for (std::int64_t n = 0; n < numel; ++n) {
    std::int64_t src = t.offset;
    for (std::size_t d = 0; d < dims; ++d) src += idx[d] * t.stride[d];
    std::memcpy(&out[static_cast<std::size_t>(n) * elem], data + static_cast<std::size_t>(src) * elem, elem);
    for (std::size_t d = dims; d-- > 0;) {
      if (++idx[d] < t.size[d]) break;
      idx[d] = 0;
    }
  }
}

/// The element range [lo, hi] a view touches; false when a size or stride is negative.
bool viewExtent(const TensorRef& t, std::int64_t& lo, std::int64_t& hi) {
  lo = hi = t.offset;
  for (std::size_t d = 0; d < t.size.size(); ++d) {
    if (t.size[d] < 0 || t.stride[d] < 0) return false;
    if (t.size[d] == 0) { hi = lo - 1; return true; }
    hi += (t.size[d] - 1) * t.stride[d];
  }
  return true;
}

}  // namespace

const char* torchDTypeName(TorchDType d) {
  switch (d) {
    case TorchDType::kFloat32: return "float32";
    case TorchDType::kFloat64: return "float64";
    case TorchDType::kFloat16: return "float16";
    case TorchDType::kInt64: return "int64";
    case TorchDType::kInt32: return "int32";
    case TorchDType::kInt16: return "int16";
    case TorchDType::kInt8: return "int8";
    case TorchDType::kUInt8: return "uint8";
    case TorchDType::kBool: return "bool";
  }
  return "?";
}

std::size_t torchDTypeSize(TorchDType d) {
  switch (d) {
    case TorchDType::kFloat64: case TorchDType::kInt64: return 8;
    case TorchDType::kFloat32: case TorchDType::kInt32: return 4;
    case TorchDType::kFloat16: case TorchDType::kInt16: return 2;
    default: return 1;
  }
}

std::int64_t StoredTensor::numel() const {
  std::int64_t n = 1;
  for (auto s : shape) n *= s;
  return n;
}

std::vector<float> StoredTensor::toFloats() const {
  const std::size_t n = static_cast<std::size_t>(numel());
  std::vector<float> out(n);
  if (dtype == TorchDType::kFloat32) {
    std::memcpy(out.data(), bytes.data(), n * 4);
  } else if (dtype == TorchDType::kFloat64) {
    for (std::size_t i = 0; i < n; ++i) {
      double d;
      std::memcpy(&d, &bytes[i * 8], 8);
      out[i] = static_cast<float>(d);
    }
  } else {
    throw std::invalid_argument(name + ": a " + torchDTypeName(dtype) + " tensor, not floating point");
  }
  return out;
}

std::string StoredTensor::shapeString() const {
  std::string s;
  for (std::size_t d = 0; d < shape.size(); ++d) s += (d ? "x" : "") + std::to_string(shape[d]);
  return s.empty() ? "scalar" : s;
}

const StoredTensor* StateDict::find(const std::string& name) const {
  for (const auto& t : tensors) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

StateDict parseLegacyTorchStateDict(const std::vector<unsigned char>& bytes, const fs::path& file) {
  if (bytes.size() >= 4 && bytes[0] == 'P' && bytes[1] == 'K' && bytes[2] == 3 && bytes[3] == 4) {
    throw core::FileError(file, "a zip-format torch.save file (PyTorch >= 1.6); only the legacy format is read here");
  }
  std::size_t pos = 0;
  Unpickler::Storages storages;
  const auto next = [&] { return Unpickler(bytes, pos, file, storages).load(); };
  const ValuePtr magic = next();
  const auto* m = std::get_if<std::int64_t>(&magic->v);
  if (!m || *m != kLegacyMagicLow64) throw core::FileError(file, "not a legacy torch.save file (no magic number)");
  const ValuePtr version = next();
  if (!std::holds_alternative<std::int64_t>(version->v) || std::get<std::int64_t>(version->v) != 1001) {
    throw core::FileError(file, "legacy torch.save protocol version is not 1001");
  }
  const ValuePtr info = next();
  if (const auto* d = std::get_if<Dict>(&info->v)) {
    for (const auto& [k, v] : *d) {
      const auto* ks = std::get_if<std::string>(&k->v);
      if (ks && *ks == "little_endian" && std::holds_alternative<bool>(v->v) && !std::get<bool>(v->v)) {
        throw core::FileError(file, "written on a big-endian machine: not supported");
      }
    }
  }
  const ValuePtr root = next();
  const auto* dict = std::get_if<Dict>(&root->v);
  if (!dict) throw core::FileError(file, "the saved object is not a dict of tensors (a state dict)");
  const ValuePtr keys_v = next();
  const auto* keys = std::get_if<List>(&keys_v->v);
  if (!keys) throw core::FileError(file, "the storage key list is missing");
  // The raw storages, in the order of the key list: int64 element count, then the elements.
  std::map<std::string, std::pair<std::size_t, std::int64_t>> data;  // key -> (byte offset, numel)
  for (const auto& k : *keys) {
    const auto* key = std::get_if<std::string>(&k->v);
    if (!key) throw core::FileError(file, "a storage key is not a string");
    const auto it = storages.find(*key);
    if (it == storages.end()) throw core::FileError(file, "storage " + *key + " listed but used by no tensor");
    if (bytes.size() - pos < 8) throw core::FileError(file, "truncated in the data of storage " + *key + " (byte " + std::to_string(pos) + ")");
    std::int64_t numel;
    std::memcpy(&numel, &bytes[pos], 8);
    pos += 8;
    if (numel != it->second->numel) {
      throw core::FileError(file, "storage " + *key + " holds " + std::to_string(numel) + " elements, its tensors say " +
                                      std::to_string(it->second->numel));
    }
    const std::size_t n = static_cast<std::size_t>(numel) * torchDTypeSize(it->second->dtype);
    if (bytes.size() - pos < n) throw core::FileError(file, "truncated in the data of storage " + *key + " (byte " + std::to_string(pos) + ")");
    data[*key] = {pos, numel};
    pos += n;
  }
  if (pos != bytes.size()) throw core::FileError(file, std::to_string(bytes.size() - pos) + " bytes after the last storage");
  StateDict out;
  out.file = file;
  for (const auto& [k, v] : *dict) {
    const auto* name = std::get_if<std::string>(&k->v);
    if (!name) throw core::FileError(file, "a state-dict key is not a string");
    const auto* t = std::get_if<TensorRef>(&v->v);
    if (!t) throw core::FileError(file, "tensor '" + *name + "': the value is not a tensor");
    const auto d = data.find(t->storage->key);
    if (d == data.end()) throw core::FileError(file, "tensor '" + *name + "': its storage has no data");
    std::int64_t lo, hi;
    if (!viewExtent(*t, lo, hi) || lo < 0 || hi >= t->storage->numel) {
      throw core::FileError(file, "tensor '" + *name + "': its view lies outside its storage");
    }
    StoredTensor st;
    st.name = *name;
    st.dtype = t->storage->dtype;
    st.shape = t->size;
    gather(&bytes[d->second.first], torchDTypeSize(st.dtype), *t, st.bytes);
    out.tensors.push_back(std::move(st));
  }
  return out;
}

StateDict readLegacyTorchStateDict(const fs::path& path) {
  const std::vector<char> raw = readBinaryFile(path);
  return parseLegacyTorchStateDict(std::vector<unsigned char>(raw.begin(), raw.end()), path);
}

}  // namespace semfuse::io
