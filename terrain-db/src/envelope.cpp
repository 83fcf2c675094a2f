#include "furrow/terrain_db/envelope.h"
#include "errors.h"

#include <zlib.h>
#include <zstd.h>

#include <cstring>
#include <limits>
#include <memory>

namespace furrow::tdb {

namespace le {
void put_u16(std::uint8_t* p, std::uint16_t v) noexcept { p[0] = std::uint8_t(v), p[1] = std::uint8_t(v >> 8); }
void put_u32(std::uint8_t* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = std::uint8_t(v >> (8 * i));
}
void put_f64(std::uint8_t* p, double v) noexcept {
  std::uint64_t bits;
  std::memcpy(&bits, &v, 8);
  for (int i = 0; i < 8; ++i) p[i] = std::uint8_t(bits >> (8 * i));
}
std::uint16_t get_u16(const std::uint8_t* p) noexcept { return std::uint16_t(p[0] | (p[1] << 8)); }
std::uint32_t get_u32(const std::uint8_t* p) noexcept {
  return std::uint32_t{p[0]} | (std::uint32_t{p[1]} << 8) | (std::uint32_t{p[2]} << 16) | (std::uint32_t{p[3]} << 24);
}
double get_f64(const std::uint8_t* p) noexcept {
  std::uint64_t bits = 0;
  for (int i = 0; i < 8; ++i) bits |= std::uint64_t{p[i]} << (8 * i);
  double v;
  std::memcpy(&v, &bits, 8);
  return v;
}
}  // namespace le

namespace {

std::uint32_t header_crc(const std::uint8_t* envelope, std::span<const std::uint8_t> layer_header) {
  uLong crc = ::crc32(0L, envelope, 20);
  if (!layer_header.empty()) crc = ::crc32(crc, layer_header.data(), static_cast<uInt>(layer_header.size()));
  return static_cast<std::uint32_t>(crc);
}

}  // namespace

bool is_envelope(std::span<const std::uint8_t> blob) noexcept {
  return blob.size() >= 4 && std::memcmp(blob.data(), kEnvelopeMagic, 4) == 0;
}

Result<Envelope> read_envelope(std::span<const std::uint8_t> blob, const EnvelopeExpect& expect) {
  const char* name = expect.name;
  if (blob.size() < kEnvelopeHeaderBytes) return corrupt(name, "truncated (" + std::to_string(blob.size()) + " bytes)");
  const std::uint8_t* p = blob.data();
  if (!is_envelope(blob)) return corrupt(name, "bad magic");
  const std::size_t hn = le::get_u16(p + 10);
  if (hn > kMaxLayerHeaderBytes || blob.size() < kEnvelopeHeaderBytes + hn) return corrupt(name, "truncated layer header");
  const auto layer_header = blob.subspan(kEnvelopeHeaderBytes, hn);
  // The CRC first: every later message is about a header known to be as written.
  if (header_crc(p, layer_header) != le::get_u32(p + 20)) return corrupt(name, "header checksum mismatch");
  if (p[4] != kEnvelopeVersion)
    return make_error(ErrorCode::kUnsupported, std::string(name) + " tile: blob envelope version " + std::to_string(p[4]) +
                                                   " is not supported by this build (reads " + std::to_string(kEnvelopeVersion) + ")");
  if (p[5] != static_cast<std::uint8_t>(expect.layer))
    return corrupt(name, "the blob belongs to layer " + std::to_string(p[5]) + ", not " + std::to_string(static_cast<int>(expect.layer)));
  Envelope e;
  e.layer = expect.layer;
  e.version = le::get_u16(p + 6);
  if (e.version == 0) return corrupt(name, "format version 0");
  if (e.version > expect.newest_version)
    return make_error(ErrorCode::kUnsupported, std::string(name) + " tile format version " + std::to_string(e.version) +
                                                   " is newer than this build reads (" + std::to_string(expect.newest_version) + ")");
  e.flags = le::get_u16(p + 8);
  if (e.flags != kEnvelopeZstd) return corrupt(name, "unknown flags " + std::to_string(e.flags));
  const std::uint32_t stored = le::get_u32(p + 12);
  e.raw_bytes = le::get_u32(p + 16);
  if (blob.size() != kEnvelopeHeaderBytes + hn + std::size_t{stored}) return corrupt(name, "truncated, or trailing bytes");
  if (e.raw_bytes > expect.max_raw_bytes) return corrupt(name, "absurd payload size (" + std::to_string(e.raw_bytes) + " bytes)");
  e.layer_header = layer_header;
  e.payload = blob.subspan(kEnvelopeHeaderBytes + hn, stored);
  // zstd ignores its frame header's unused bit (RFC 8878, 3.1.1.1.1), the one payload bit that
  // neither checksum sees: a blob with it set was damaged, since no writer sets it.
  if (e.payload.size() > 4 && (e.payload[4] & 0x10) != 0) return corrupt(name, "payload frame header damaged (unused bit set)");
  // One frame, with its content checksum (every writer sets it), filling the payload exactly: no
  // trailing frame escapes the checksum.
  if (e.payload.size() <= 4 || (e.payload[4] & 0x04) == 0) return corrupt(name, "payload frame has no content checksum");
  const std::size_t frame = ZSTD_findFrameCompressedSize(e.payload.data(), e.payload.size());
  if (ZSTD_isError(frame) || frame != e.payload.size()) return corrupt(name, "payload is not exactly one zstd frame");
  // The frame must promise the size the header says before anyone allocates for it.
  const unsigned long long content = ZSTD_getFrameContentSize(e.payload.data(), e.payload.size());
  if (content == ZSTD_CONTENTSIZE_ERROR || content == ZSTD_CONTENTSIZE_UNKNOWN || content != e.raw_bytes)
    return corrupt(name, "payload size does not match the header");
  return e;
}

Status unpack_payload(const Envelope& e, std::span<std::uint8_t> out, const char* name) {
  if (out.size() != e.raw_bytes) return make_error(ErrorCode::kInvalidArgument, std::string(name) + " tile: output does not match the payload size");
  // One decompression context per thread, reused: creating one per tile costs more than a decode.
  thread_local std::unique_ptr<ZSTD_DCtx, decltype(&ZSTD_freeDCtx)> dctx(ZSTD_createDCtx(), &ZSTD_freeDCtx);
  if (!dctx) return make_error(ErrorCode::kIo, "zstd: out of memory");
  const std::size_t got = ZSTD_decompressDCtx(dctx.get(), out.data(), out.size(), e.payload.data(), e.payload.size());
  if (ZSTD_isError(got)) return corrupt(name, std::string("payload does not decompress: ") + ZSTD_getErrorName(got));
  if (got != e.raw_bytes) return corrupt(name, "payload decompressed to the wrong size");
  return Status::Ok();
}

Result<std::vector<std::uint8_t>> unpack_payload(const Envelope& e, const char* name) {
  std::vector<std::uint8_t> raw(e.raw_bytes);
  if (auto st = unpack_payload(e, raw, name); !st) return std::move(st).error();
  return raw;
}

void reseal_envelope(std::span<std::uint8_t> blob) noexcept {
  if (blob.size() < kEnvelopeHeaderBytes) return;
  const std::size_t hn = le::get_u16(blob.data() + 10);
  if (hn > kMaxLayerHeaderBytes || blob.size() < kEnvelopeHeaderBytes + hn) return;
  le::put_u32(blob.data() + 12, static_cast<std::uint32_t>(blob.size() - kEnvelopeHeaderBytes - hn));
  le::put_u32(blob.data() + 20, header_crc(blob.data(), blob.subspan(kEnvelopeHeaderBytes, hn)));
}

Result<std::vector<std::uint8_t>> seal_envelope(Layer layer, std::uint16_t version, std::span<const std::uint8_t> layer_header,
                                                std::span<const std::uint8_t> raw, const SealOptions& options) {
  if (layer_header.size() > kMaxLayerHeaderBytes) return make_error(ErrorCode::kInvalidArgument, "layer header over 256 bytes");
  if (raw.size() > std::numeric_limits<std::uint32_t>::max()) return make_error(ErrorCode::kInvalidArgument, "payload over 4 GiB");
  const std::size_t hn = layer_header.size();
  std::vector<std::uint8_t> blob(kEnvelopeHeaderBytes + hn + ZSTD_compressBound(raw.size()));
  std::unique_ptr<ZSTD_CCtx, decltype(&ZSTD_freeCCtx)> cctx(ZSTD_createCCtx(), &ZSTD_freeCCtx);
  if (!cctx) return make_error(ErrorCode::kIo, "zstd: out of memory");
  ZSTD_CCtx_setParameter(cctx.get(), ZSTD_c_compressionLevel, options.zstd_level);
  ZSTD_CCtx_setParameter(cctx.get(), ZSTD_c_checksumFlag, 1);
  const std::size_t zn = ZSTD_compress2(cctx.get(), blob.data() + kEnvelopeHeaderBytes + hn, blob.size() - kEnvelopeHeaderBytes - hn,
                                        raw.data(), raw.size());
  if (ZSTD_isError(zn)) return make_error(ErrorCode::kIo, std::string("zstd: ") + ZSTD_getErrorName(zn));
  blob.resize(kEnvelopeHeaderBytes + hn + zn);
  std::uint8_t* p = blob.data();
  std::memcpy(p, kEnvelopeMagic, 4);
  p[4] = kEnvelopeVersion;
  p[5] = static_cast<std::uint8_t>(layer);
  le::put_u16(p + 6, version);
  le::put_u16(p + 8, kEnvelopeZstd);
  le::put_u16(p + 10, static_cast<std::uint16_t>(hn));
  le::put_u32(p + 12, static_cast<std::uint32_t>(zn));
  le::put_u32(p + 16, static_cast<std::uint32_t>(raw.size()));
  if (hn > 0) std::memcpy(p + kEnvelopeHeaderBytes, layer_header.data(), hn);
  le::put_u32(p + 20, header_crc(p, layer_header));
  return blob;
}

}  // namespace furrow::tdb
