// jobs/tar.hpp: a minimal ustar (POSIX tar) writer (jobs layer; plain C++17). Enough
// for the job archive: regular files with names of up to 255 bytes, no links.
//
//   out += tar_header("abc/params.json", text.size(), mtime);
//   out += text;
//   out += tar_padding(text.size());
//   ...
//   out += tar_end();
#pragma once

#include <cstdint>
#include <string>

namespace mps::jobs {

// The 512-byte header of a regular file (mode 0644). Empty if the name does not fit
// ustar's 100-byte name + 155-byte prefix split or size is 8 GiB or more.
std::string tar_header(const std::string& name, std::uint64_t size, std::int64_t mtime);
// Zero bytes that round a member of `size` bytes up to a multiple of 512.
std::string tar_padding(std::uint64_t size);
// The end of an archive: two zero blocks.
std::string tar_end();

}  // namespace mps::jobs
