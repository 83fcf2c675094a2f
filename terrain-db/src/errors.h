#pragma once
// The error terrain-db's decoders return for bytes that are not what they claim to be.

#include <string>

#include "furrow/terrain_db/result.h"

namespace furrow::tdb {

inline Error corrupt(const std::string& what) { return make_error(ErrorCode::kCorrupt, what); }
// "<layer name> tile: <what>".
inline Error corrupt(const char* name, const std::string& what) { return corrupt(std::string(name) + " tile: " + what); }

}  // namespace furrow::tdb
