// learned_constraint.cpp: the exported header's translation unit for plan_sphere.cpp.
// Compile with the export folder on the include path; LC_CONSTRAINT_HEADER / LC_CONSTRAINT_CLASS name the
// header and class that `learned-constraints export` wrote (see plan_sphere.cpp for the commands).
#ifndef LC_CONSTRAINT_HEADER
#define LC_CONSTRAINT_HEADER "LearnedSphereConstraint.h"
#endif
#ifndef LC_CONSTRAINT_CLASS
#define LC_CONSTRAINT_CLASS LearnedSphereConstraint
#endif

#include LC_CONSTRAINT_HEADER

#include <memory>

#include "make_constraint.h"

ompl::base::ConstraintPtr makeLearnedConstraint()
{
    return std::make_shared<learned_constraints::LC_CONSTRAINT_CLASS>();
}
