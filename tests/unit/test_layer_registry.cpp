// The layer registry and the blob envelope: each module's codec registered once, verify walking
// the registry (unknown layers named by id), and every registered decoder refusing every
// truncated prefix, flipped byte, foreign layer and newer version of its newest blob.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "furrow/terrain_db/database.h"
#include "furrow/terrain_db/envelope.h"
#include "furrow/terrain_db/layer_registry.h"
#include "furrow/terrain_db/verify.h"
#include "layers_support.h"
#include "test_support.h"

namespace furrow {
namespace {

namespace fs = std::filesystem;

std::vector<std::uint8_t> newest_golden(const std::string& name) {
  std::ifstream in(fs::path(FURROW_TEST_DATA_DIR) / "layers" / name, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The layer header and raw payload an envelope holds (empty when it does not open).
std::vector<std::uint8_t> payload_of(const std::vector<std::uint8_t>& blob, const tdb::LayerCodec& codec) {
  auto e = tdb::read_envelope(blob, {codec.id, codec.name.c_str(), codec.newest_version, 1u << 30});
  if (!e) return {};
  auto raw = tdb::unpack_payload(*e, codec.name.c_str());
  if (!raw) return {};
  std::vector<std::uint8_t> out(e->layer_header.begin(), e->layer_header.end());
  out.insert(out.end(), raw->begin(), raw->end());
  return out;
}

TEST(LayerRegistry, ModulesRegisterTheirLayersOnce) {
  const auto core = tdb::LayerRegistry::core();
  EXPECT_NE(core.find(tdb::Layer::kHeight), nullptr);
  EXPECT_NE(core.find("soil"), nullptr);
  EXPECT_NE(core.find("relief"), nullptr);
  EXPECT_EQ(core.find(tdb::Layer::kTracks), nullptr);  // terrain-db does not know the tracks layer
  const auto& all = test::world_layers();
  ASSERT_NE(all.find("tracks"), nullptr);
  EXPECT_EQ(all.find("tracks")->id, tdb::Layer::kTracks);
  auto again = all;
  EXPECT_FALSE(again.add(*all.find("tracks")));  // the same id twice
  tdb::LayerCodec nameless;
  nameless.id = tdb::Layer::kDust;
  EXPECT_FALSE(again.add(nameless));
  EXPECT_EQ(tdb::layer_name(all, 1), "tracks");
  EXPECT_EQ(tdb::layer_name(all, 9), "layer 9 (unknown)");
}

// Each registered layer's newest golden blob: in the envelope, described, and every damage refused.
TEST(LayerRegistry, EveryDecoderRefusesEveryDamage) {
  const std::map<std::string, std::string> newest = {
      {"height", "height_v2.blob"}, {"soil", "soil_v2.blob"}, {"relief", "relief_v3.blob"}, {"tracks", "tracks_v4.blob"},
      {"track_patches", "track_patches_v1.blob"}};
  for (const auto& codec : test::world_layers().codecs()) {
    ASSERT_TRUE(newest.count(codec.name)) << "no golden blob for layer " << codec.name;
    const auto blob = newest_golden(newest.at(codec.name));
    ASSERT_GT(blob.size(), tdb::kEnvelopeHeaderBytes) << codec.name;
    ASSERT_TRUE(tdb::is_envelope(blob)) << codec.name;
    EXPECT_EQ(tdb::blob_version(blob), codec.newest_version) << codec.name;
    ASSERT_TRUE(codec.decode(blob)) << codec.name;
    std::string version = "v";
    version += std::to_string(codec.newest_version);
    EXPECT_EQ(codec.describe(blob).rfind(version, 0), 0u) << codec.describe(blob);
    for (std::size_t n = 0; n < blob.size(); ++n) {
      const std::vector<std::uint8_t> cut(blob.begin(), blob.begin() + static_cast<std::ptrdiff_t>(n));  // exactly n bytes
      EXPECT_FALSE(codec.decode(cut)) << codec.name << " truncated to " << n;
    }
    // A flipped bit is refused, or it is one zstd does not read (a spare bit of an entropy
    // table): then the tile decodes to exactly the same layer header and payload.
    const auto same = payload_of(blob, codec);
    std::size_t benign = 0;
    for (std::size_t k = 0; k < blob.size(); ++k)
      for (std::uint8_t mask : {std::uint8_t{0x01}, std::uint8_t{0x10}, std::uint8_t{0x80}}) {
        auto bad = blob;
        bad[k] ^= mask;
        if (!codec.decode(bad)) continue;
        ++benign;
        EXPECT_EQ(payload_of(bad, codec), same) << codec.name << " byte " << k << " ^ " << int(mask) << " decodes to another tile";
      }
    EXPECT_LT(benign, blob.size() / 10) << codec.name;
    // A newer version, with the header checksum made valid: unsupported, not corrupt.
    std::vector<std::uint8_t> newer(blob.begin(), blob.end());
    newer.at(6) = static_cast<std::uint8_t>(codec.newest_version + 1);
    tdb::reseal_envelope(newer);
    auto st = codec.decode(newer);
    ASSERT_FALSE(st) << codec.name;
    EXPECT_EQ(st.error().code, ErrorCode::kUnsupported) << st.error().message;
    // The same bytes under another layer's id are refused by name.
    auto foreign = blob;
    foreign[5] = static_cast<std::uint8_t>(codec.id == tdb::Layer::kSoil ? tdb::Layer::kRelief : tdb::Layer::kSoil);
    tdb::reseal_envelope(foreign);
    auto fst = codec.decode(foreign);
    ASSERT_FALSE(fst) << codec.name;
    EXPECT_NE(fst.error().message.find("belongs to layer"), std::string::npos) << fst.error().message;
  }
}

TEST(Envelope, RefusesABlobThatLiesAboutItsPayload) {
  const std::vector<std::uint8_t> header = {1, 2, 3};
  const std::vector<std::uint8_t> raw(1000, 7);
  auto blob = tdb::seal_envelope(tdb::Layer::kDust, 4, header, raw);
  ASSERT_TRUE(blob);
  auto e = tdb::read_envelope(*blob, {tdb::Layer::kDust, "dust", 4, 1000});
  ASSERT_TRUE(e) << e.error().message;
  EXPECT_EQ(e->version, 4);
  EXPECT_EQ(std::vector<std::uint8_t>(e->layer_header.begin(), e->layer_header.end()), header);
  auto back = tdb::unpack_payload(*e, "dust");
  ASSERT_TRUE(back);
  EXPECT_EQ(*back, raw);
  // A bound smaller than the payload: refused before anything is allocated.
  EXPECT_FALSE(tdb::read_envelope(*blob, {tdb::Layer::kDust, "dust", 4, 999}));
  // A raw size that the frame does not promise.
  auto lie = *blob;
  lie[16] = 0xff;
  tdb::reseal_envelope(lie);
  EXPECT_FALSE(tdb::read_envelope(lie, {tdb::Layer::kDust, "dust", 4, 1u << 30}));
  // Deterministic.
  EXPECT_EQ(*tdb::seal_envelope(tdb::Layer::kDust, 4, header, raw), *blob);
}

// verify_world walks the registry: a layer the caller did not register, or that no build knows,
// is reported by name or id; with the tracks layer registered its tiles are checked.
TEST(LayerRegistry, VerifyNamesLayersNoCodecKnows) {
  test::TempDir dir;
  const fs::path world = dir / "g.furrow";
  fs::copy_file(fs::path(FURROW_TEST_DATA_DIR) / "golden_v1.furrow", world);
  {
    auto db = tdb::TerrainDb::open(world, tdb::OpenMode::kReadWrite);
    ASSERT_TRUE(db);
    tdb::TileWrite w;
    w.layer = static_cast<tdb::Layer>(9);
    w.id = {0, 0, 0};
    w.blob = {1, 2, 3};
    ASSERT_TRUE(db->write_tiles({&w, 1}));
  }
  tdb::VerifyOptions o;
  o.layers = &test::world_layers();
  auto r = tdb::verify_world(world, o);
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->ok);
  ASSERT_EQ(r->errors.size(), 1u);
  EXPECT_NE(r->errors[0].find("layer 9 (unknown)"), std::string::npos) << r->errors[0];
  auto db = tdb::TerrainDb::open(world);
  ASSERT_TRUE(db);
  auto layers = db->layers();
  ASSERT_TRUE(layers);
  ASSERT_EQ(layers->size(), 2u);
  EXPECT_EQ((*layers)[1].layer, 9);
  EXPECT_EQ((*layers)[1].tiles, 1u);
  EXPECT_EQ((*layers)[1].blob_bytes, 3u);
}

}  // namespace
}  // namespace furrow
