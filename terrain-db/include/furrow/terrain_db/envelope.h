#pragma once
// The blob envelope: one container for every layer's tiles (height, tracks, soil, relief, and
// the layers modules add: dust, ocean). A layer's codec puts a small fixed header of its own
// (sizes, ranges: what a reader needs before it decompresses) and a payload into it; the
// envelope names the layer and its format version and guards every byte.
//
// Layout (little-endian):
//   0  char[4] magic "FRLB"
//   4  u8      envelope version (1)
//   5  u8      layer id (tdb::Layer; a blob stored under another layer is refused)
//   6  u16     the layer's format version (the codec's; a reader refuses newer ones)
//   8  u16     flags: kEnvelopeZstd (the payload is one zstd frame with its content checksum),
//              set in every blob this version writes; other bits are refused
//   10 u16     layer header bytes H (<= kMaxLayerHeaderBytes)
//   12 u32     payload bytes as stored
//   16 u32     payload bytes after decompression (the raw payload)
//   20 u32     CRC-32 of bytes [0, 20) and of the H layer header bytes
//   24 H bytes the layer header
//   24+H       the payload
// The header CRC covers the envelope and the layer header, zstd's XXH64 the payload: together
// every byte of the blob. Readers check sizes before they allocate: a forged header cannot make
// a small blob cost a large allocation (the layer passes its bound on the raw payload).
//
// Blobs written before the envelope (height v1 "FRHT", soil/relief v1 "FSOL"/"FREL", tracks v1
// and v2 "FTRK") are still read by their codecs, which tell the two apart by the magic.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "furrow/terrain_db/result.h"
#include "furrow/terrain_db/tile_id.h"

namespace furrow::tdb {

inline constexpr char kEnvelopeMagic[4] = {'F', 'R', 'L', 'B'};
inline constexpr std::uint8_t kEnvelopeVersion = 1;
inline constexpr std::size_t kEnvelopeHeaderBytes = 24;
inline constexpr std::size_t kMaxLayerHeaderBytes = 256;
inline constexpr std::uint16_t kEnvelopeZstd = 1;

// Whether the blob starts with the envelope's magic (the codecs branch on it for old blobs).
bool is_envelope(std::span<const std::uint8_t> blob) noexcept;

// What a validated envelope holds; the spans point into the blob.
struct Envelope {
  Layer layer = Layer::kHeight;
  std::uint16_t version = 0;  // the layer's format version
  std::uint16_t flags = 0;
  std::span<const std::uint8_t> layer_header;
  std::span<const std::uint8_t> payload;  // as stored (compressed when kEnvelopeZstd)
  std::uint32_t raw_bytes = 0;            // the payload's size after decompression
};

struct EnvelopeExpect {
  Layer layer = Layer::kHeight;
  const char* name = "";               // the layer's name in messages ("soil tile: ...")
  std::uint16_t newest_version = 1;    // newer versions are kUnsupported
  std::size_t max_raw_bytes = 0;       // the largest raw payload the layer can hold
};

// Checks the magic, the envelope version, the header CRC, the layer, the version (1..newest),
// the flags and the sizes against the blob and against max_raw_bytes. Does not decompress.
Result<Envelope> read_envelope(std::span<const std::uint8_t> blob, const EnvelopeExpect& expect);

// The raw payload into caller memory (out.size() must be raw_bytes); checks zstd's checksum and
// that the frame decompresses to exactly raw_bytes. One decompression context per thread.
Status unpack_payload(const Envelope& envelope, std::span<std::uint8_t> out, const char* name);
// The same, allocating.
Result<std::vector<std::uint8_t>> unpack_payload(const Envelope& envelope, const char* name);

struct SealOptions {
  int zstd_level = 9;
};
// Puts a layer header and a raw payload into an envelope. Deterministic: equal inputs give equal
// bytes. Fails on a layer header over kMaxLayerHeaderBytes or a payload over 4 GiB.
Result<std::vector<std::uint8_t>> seal_envelope(Layer layer, std::uint16_t version, std::span<const std::uint8_t> layer_header,
                                                std::span<const std::uint8_t> raw_payload, const SealOptions& options = {});

// Rewrites the stored-payload size (from the blob's length) and the header CRC of an envelope
// whose fields were edited: for tests and fuzz targets that forge headers past the checksum.
// Does nothing to a blob shorter than its headers.
void reseal_envelope(std::span<std::uint8_t> blob) noexcept;

// Little-endian field access for layer headers (one implementation for every codec).
namespace le {
void put_u16(std::uint8_t* p, std::uint16_t v) noexcept;
void put_u32(std::uint8_t* p, std::uint32_t v) noexcept;
void put_f64(std::uint8_t* p, double v) noexcept;
std::uint16_t get_u16(const std::uint8_t* p) noexcept;
std::uint32_t get_u32(const std::uint8_t* p) noexcept;
double get_f64(const std::uint8_t* p) noexcept;
}  // namespace le

}  // namespace furrow::tdb
