/* Counter-based random numbers: every random number of grit is a hash of (seed, stream, id),
 * so initial states do not depend on the rank count and a restart has no generator state. */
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
