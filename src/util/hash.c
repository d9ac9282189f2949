/* Counter-based random numbers: every random number of grit is a hash of (seed, stream, id),
 * so initial states do not depend on the rank count and a restart has no generator state.
 * And the CRC-32 of the checkpoints' checksums. */
#include "util.h"
#include <stdint.h>

static inline uint64_t SplitMix64(uint64_t z)
{
  z += 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

PetscReal GritHashUniform(PetscInt seed, PetscInt stream, PetscInt id)
{
  const uint64_t h = SplitMix64(SplitMix64(SplitMix64((uint64_t)seed) ^ (uint64_t)stream) ^ (uint64_t)id);
  return (PetscReal)(h >> 11) * (1.0 / 9007199254740992.0);
}

/* CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320): the checksum of zlib and of Python's
 * zlib.crc32, so a file's checksums can be recomputed by other tools. crc: 0 to start. */
unsigned int GritCRC32(unsigned int crc, const void *buf, size_t n)
{
  static uint32_t table[256];
  static int      ready = 0;
  const unsigned char *p = (const unsigned char *)buf;
  uint32_t             c = ~(uint32_t)crc;
  if (!ready) {
    for (uint32_t k = 0; k < 256; k++) {
      uint32_t v = k;
      for (int b = 0; b < 8; b++) v = v & 1 ? 0xEDB88320u ^ (v >> 1) : v >> 1;
      table[k] = v;
    }
    ready = 1;
  }
  for (size_t i = 0; i < n; i++) c = table[(c ^ p[i]) & 0xff] ^ (c >> 8);
  return ~c;
}
