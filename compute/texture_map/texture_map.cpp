#include "texture_map/texture_map.h"

#include <algorithm>
#include <cmath>
#include <system_error>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include "base/durable_file.h"
#include "base/error.h"
#include "base/parse.h"

namespace btf {
namespace fs = std::filesystem;
namespace {
constexpr const char* kFormat = "btf-texture-map 1";
}

ExemplarCoordinates map_lookup(const TextureMap& map, double u, double v) {
    require(map.width > 0 && map.height > 0 && map.exemplar_width > 0 && map.exemplar_height > 0, "an empty texture map");
    require(std::isfinite(u) && std::isfinite(v), "texture map lookup at a non-finite coordinate");
    // As the shader: wrap, scale, the texel (clamped: a wrapped coordinate just below 1 may round up
    // to the map's size), and the position within it carried over to the exemplar.
    const double mx = (u - std::floor(u)) * map.width, my = (v - std::floor(v)) * map.height;
    const double tx = std::min(std::floor(mx), double(map.width - 1)), ty = std::min(std::floor(my), double(map.height - 1));
    const auto px = uint32_t(tx), py = uint32_t(ty);
    return {(map.x(px, py) + (mx - tx)) / map.exemplar_width, (map.y(px, py) + (my - ty)) / map.exemplar_height};
}

void write_texture_map(const fs::path& file, const TextureMapFile& m) {
    const TextureMap& map = m.map;
    require(map.width > 0 && map.height > 0 && map.coords.size() == std::size_t{map.width} * map.height * 2, file.string(),
            ": an empty or inconsistent map");
    OIIO::ImageSpec spec(int(map.width), int(map.height), 2, OIIO::TypeDesc::UINT);
    spec.channelnames = {"X", "Y"};
    spec.attribute("compression", "zip");
    spec.attribute("btf:format", kFormat);
    spec.attribute("btf:exemplarWidth", int(map.exemplar_width));
    spec.attribute("btf:exemplarHeight", int(map.exemplar_height));
    spec.attribute("btf:sourceName", m.source_name);
    spec.attribute("btf:sourceKey", m.source_key);
    spec.attribute("btf:seed", std::to_string(m.seed));
    spec.attribute("btf:jitter", float(m.jitter));
    spec.attribute("btf:periodic", int(m.periodic));
    spec.attribute("btf:jitterMinSpacing", int(m.jitter_min_spacing));
    fs::path temp = temporary_beside(file);
    temp += ".exr";  // OpenImageIO picks the format by the extension
    auto out = OIIO::ImageOutput::create("exr");
    require(out != nullptr, file.string(), ": no OpenEXR writer (", OIIO::geterror(), ")");
    const bool ok = out->open(temp.string(), spec) && out->write_image(OIIO::TypeDesc::UINT, map.coords.data()) && out->close();
    if (!ok) {
        const std::string why = out->geterror();
        std::error_code ec;
        fs::remove(temp, ec);
        fail(file.string(), ": cannot write (", why, ")");
    }
    commit_file(temp, file);
}

namespace {
// The map in an opened reader, `name` naming it in errors.
TextureMapFile read_opened_map(OIIO::ImageInput& in, const std::string& name) {
    const OIIO::ImageSpec& spec = in.spec();
    require(in.format_name() == std::string("openexr") && spec.get_string_attribute("btf:format") == kFormat, name,
            ": not a texture map (no \"btf:format\" = \"", kFormat, "\" in its header)");
    require(spec.nchannels == 2 && spec.channelnames.size() == 2 && spec.channelnames[0] == "X" && spec.channelnames[1] == "Y" &&
                spec.format == OIIO::TypeDesc::UINT,
            name, ": a texture map has two uint32 channels X and Y");
    require(spec.width > 0 && spec.height > 0, name, ": a texture map of no texels");
    TextureMapFile m;
    TextureMap& map = m.map;
    map.width = uint32_t(spec.width), map.height = uint32_t(spec.height);
    const int ew = spec.get_int_attribute("btf:exemplarWidth"), eh = spec.get_int_attribute("btf:exemplarHeight");
    require(ew > 0 && eh > 0, name, ": btf:exemplarWidth and btf:exemplarHeight must be positive");
    map.exemplar_width = uint32_t(ew), map.exemplar_height = uint32_t(eh);
    m.source_name = spec.get_string_attribute("btf:sourceName");
    m.source_key = spec.get_string_attribute("btf:sourceKey");
    const std::string seed_text = spec.get_string_attribute("btf:seed");
    const auto seed = parse_number<uint64_t>(seed_text);
    require(seed.has_value(), name, ": btf:seed must be an unsigned integer, got \"", seed_text, "\"");
    m.seed = *seed;
    m.jitter = double(spec.get_float_attribute("btf:jitter"));
    m.periodic = spec.get_int_attribute("btf:periodic", 1) != 0;
    m.jitter_min_spacing = uint32_t(std::max(1, spec.get_int_attribute("btf:jitterMinSpacing", 1)));
    map.coords.resize(std::size_t{map.width} * map.height * 2);
    require(in.read_image(0, 0, 0, 2, OIIO::TypeDesc::UINT, map.coords.data()), name, ": cannot read (", in.geterror(), ")");
    for (std::size_t i = 0; i < map.coords.size(); i += 2)
        require(map.coords[i] < map.exemplar_width && map.coords[i + 1] < map.exemplar_height, name, ": texel (",
                (i / 2) % map.width, ", ", (i / 2) / map.width, ") names exemplar texel (", map.coords[i], ", ", map.coords[i + 1],
                "), outside its ", map.exemplar_width, "x", map.exemplar_height, " texels");
    return m;
}
}  // namespace

TextureMapFile read_texture_map(const fs::path& file) {
    std::error_code ec;
    require(fs::is_regular_file(file, ec), file.string(), ": no such file");
    auto in = OIIO::ImageInput::open(file.string());
    require(in != nullptr, file.string(), ": not a readable OpenEXR file (", OIIO::geterror(), ")");
    return read_opened_map(*in, file.string());
}

TextureMapFile read_texture_map(std::span<const std::byte> encoded, const std::string& name) {
    require(!encoded.empty(), name, ": empty (a texture map is an OpenEXR file)");
    auto in = OIIO::ImageInput::create("openexr");
    require(in != nullptr, name, ": this OpenImageIO has no OpenEXR reader");
    OIIO::Filesystem::IOMemReader proxy(encoded.data(), encoded.size());
    in->set_ioproxy(&proxy);
    OIIO::ImageSpec spec;
    require(in->open(name + ".exr", spec), name, ": not a readable OpenEXR file (", in->geterror(), ")");
    return read_opened_map(*in, name);
}

void check_map_fits_model(const TextureMapFile& m, const ModelFile& model, const std::string& map_name) {
    require(!model.levels.empty(), map_name, ": the model has no levels");
    const ModelLevel& finest = model.levels[0];
    require(finest.width == m.map.exemplar_width && finest.height == m.map.exemplar_height, map_name, ": a map of a ",
            m.map.exemplar_width, "x", m.map.exemplar_height, " model (", m.source_name, "), not of this ", finest.width, "x",
            finest.height, " one (", model.source_name, ")");
    require(m.source_key.empty() || model.source_key.empty() || m.source_key == model.source_key, map_name,
            ": a map of a model of another dataset (", m.source_name, ", key ", m.source_key, "), not of ", model.source_name,
            " (key ", model.source_key, ")");
}

}  // namespace btf
