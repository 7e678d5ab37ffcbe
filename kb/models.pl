:- module(kb_models,
          [ set_model/3,            % +Run, +Which, +Facts
            model/3,                % +Run, ?Which, -Facts
            forget_models/1,        % +Run
            fact_attribute/2,       % +Fact, -Attribute
            sensed_fact/1,          % +Fact
            sensor_fact/1,          % +Fact
            condition/1,            % +Condition
            conditions/1,           % +Conditions:list
            postcondition_effects/4,% +Run, +Instruction, +Initial, -Effects
            apply_postcondition/5,  % +Run, +Instruction, +Initial, +Mode, -Result
            touched_attributes/2,   % +Instruction, -Attributes
            compare_models/5,       % +Run, +Expected, +Current, -Missing, -Unexpected
            settle/4,               % +Run, +Expected, +Sensed, -Settled
            update_fact/3,          % +Fact, +Facts, -Facts
            fact_text/2             % +Fact, -Text:string
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(lists), [member/2, append/3]).
:- use_module(library(apply), [exclude/3, include/3, maplist/3]).
:- use_module(library(error), [must_be/2]).
:- use_module(world, [with_model/3, holds/1, value/2, dist/3, normal_place/2, vocabulary/1]).
:- use_module(settings, [kb_setting/2]).
:- use_module(rules, []).

:- dynamic model_fact/3.             % Run, Which, Facts

/** <module> The three world models of a run, and how instructions change them

For each run the knowledge base keeps InitialModel (valid before the
instruction), ExpectedModel (InitialModel changed by the instruction's
postconditions) and CurrentModel (what the sensors say now), each a list of
facts such as `arm = pickup`, `hand_opening = 0.08`, `clear_hand`.

A postcondition may have conditional parts, `if C then Add else Del`. Where
C is `sensed(F)`, only the sensors can settle it after the instruction: the
expected model settles it by anticipated/1 (background knowledge of what
should happen), the current model by what the sensors concluded (mode
sensed(Facts)). Any other C is a condition on InitialModel.

    ?- apply_postcondition(r1, move(pickup), [arm = park, clear_hand],
                           anticipate, M).
    M = [clear_hand, arm = pickup].

Only facts of a sensed_attribute/1 are compared between ExpectedModel and
CurrentModel; continuous values compare within the tolerance/2 declared for
their attribute.
*/

%!  set_model(+Run, +Which, +Facts:list) is det.
set_model(Run, Which, Facts) :-
    must_be(oneof([initial, expected, current]), Which),
    % one transaction: a reader in another thread never sees the model missing
    transaction(( retractall(model_fact(Run, Which, _)),
                  assertz(model_fact(Run, Which, Facts)) )).

%!  model(+Run, ?Which, -Facts:list) is nondet.
model(Run, Which, Facts) :-
    model_fact(Run, Which, Facts).

%!  forget_models(+Run) is det.
forget_models(Run) :-
    retractall(model_fact(Run, _, _)).

%!  fact_attribute(+Fact, -Attribute) is det.
%
%   `arm = pickup` is about `arm`; a flag such as `clear_hand` is about
%   itself; `part_seen(p1, P)` about `part_seen`.
fact_attribute(A = _, A) :- !.
fact_attribute(F, A) :- functor(F, A, _).

%!  sensor_fact(+Fact) is semidet.
%
%   Fact is of a kind that sensor rules conclude: CurrentModel has it from
%   the sensors, never from memory.
sensor_fact(Fact) :-
    kb_rules:sensor_rule(_, if _ then C, _),
    \+ Fact \= C, !.

%!  sensed_fact(+Fact) is semidet.
%
%   Fact is about an attribute the sensors decide.
sensed_fact(Fact) :-
    fact_attribute(Fact, A),
    kb_rules:sensed_attribute(A), !.

%!  condition(+Condition) is semidet.
%
%   Condition holds in the model being reasoned about: a model fact,
%   `not C`, a comparison of values (kb_world:value/2), `V is E`, a
%   "knowing that" fact, or a predicate of kb_world:vocabulary/1.
condition(C) :-
    var(C), !,
    fail.
condition(not C) :- !,
    \+ condition(C).
condition(V is E) :- !,
    value(E, V0),
    V = V0.
condition(C) :-
    comparison(C, Op, A, B), !,
    value(A, VA),
    value(B, VB),
    compare_values(Op, VA, VB).
condition(C) :-
    \+ \+ clause(kb_rules:knowing_that(C), _), !,
    kb_rules:knowing_that(C).
condition(C) :-
    callable(C),
    \+ \+ vocabulary(C), !,
    call(kb_world:C).
condition(C) :-
    holds(C).

%!  conditions(+Conditions:list) is nondet.
%
%   All of Conditions hold, in order, sharing their variables.
conditions([]).
conditions([C|Cs]) :-
    condition(C),
    conditions(Cs).

comparison(A < B, <, A, B).
comparison(A > B, >, A, B).
comparison(A =< B, =<, A, B).
comparison(A >= B, >=, A, B).
comparison(A =:= B, =:=, A, B).
comparison(A =\= B, =\=, A, B).

compare_values(<, A, B) :- A < B.
compare_values(>, A, B) :- A > B.
compare_values(=<, A, B) :- A =< B.
compare_values(>=, A, B) :- A >= B.
compare_values(=:=, A, B) :- A =:= B.
compare_values(=\=, A, B) :- A =\= B.

%!  postcondition_effects(+Run, +Instruction, +Initial, -Effects) is semidet.
%
%   The effects (add/del/upd, conditional parts) of Instruction, its
%   clause evaluated in the model Initial.
postcondition_effects(Run, Instruction, Initial, Effects) :-
    with_model(Run, Initial, kb_rules:post(Instruction, Effects)), !.

%!  apply_postcondition(+Run, +Instruction, +Initial, +Mode, -Result) is semidet.
%
%   Result is Initial changed by the postconditions of Instruction. Mode
%   is `anticipate` (ExpectedModel) or sensed(SensedFacts) (CurrentModel).
apply_postcondition(Run, Instruction, Initial, Mode, Result) :-
    postcondition_effects(Run, Instruction, Initial, Effects),
    apply_effects(Effects, Run, Initial, Mode, Initial, Result).

apply_effects([], _, _, _, M, M).
apply_effects([E|Es], Run, Initial, Mode, M0, M) :-
    apply_effect(E, Run, Initial, Mode, M0, M1),
    apply_effects(Es, Run, Initial, Mode, M1, M).

apply_effect(add(F), _, _, _, M0, M) :- !,
    (   memberchk(F, M0) -> M = M0 ; append(M0, [F], M) ).
apply_effect(del(F), _, _, _, M0, M) :- !,
    exclude(unifiable_with(F), M0, M).
apply_effect(upd(A = V0), Run, Initial, _, M0, M) :- !,
    with_model(Run, Initial, normal_value(A, V0, V)),
    update_fact(A = V, M0, M).
apply_effect(if C then T else E, Run, Initial, Mode, M0, M) :- !,
    (   settled(C, Run, Initial, Mode)
    ->  apply_effects(T, Run, Initial, Mode, M0, M)
    ;   apply_effects(E, Run, Initial, Mode, M0, M)
    ).
apply_effect(if C then T, Run, Initial, Mode, M0, M) :- !,
    apply_effect(if C then T else [], Run, Initial, Mode, M0, M).

settled(sensed(F), Run, Initial, anticipate) :- !,
    with_model(Run, Initial, kb_rules:anticipated(sensed(F))), !.
settled(sensed(F), _, _, sensed(Sensed)) :- !,
    memberchk(F, Sensed).
settled(C, Run, Initial, _) :-
    with_model(Run, Initial, condition(C)), !.

unifiable_with(F, X) :- \+ F \= X.

normal_value(_, V0, V) :-
    number(V0), !,
    V is round(V0 * 10000) / 10000.
normal_value(_, V0, V) :-
    compound(V0), value(V0, V1), !,
    V is round(V1 * 10000) / 10000.
normal_value(_, V0, V) :-
    normal_place(V0, V), !.
normal_value(_, V, V).

%!  update_fact(+Fact, +Facts0, -Facts) is det.
%
%   Facts0 with Fact replacing any fact about the same attribute (UPD).
update_fact(Fact, M0, M) :-
    fact_attribute(Fact, A),
    exclude(about(A), M0, M1),
    append(M1, [Fact], M).

about(A, F) :-
    fact_attribute(F, A).

%!  touched_attributes(+Instruction, -Attributes) is det.
%
%   The attributes that some part of Instruction's postconditions may
%   change (any branch): what need not stay as it was while it runs.
touched_attributes(Instruction, Attributes) :-
    % The effects' shape is in the clause head; its body only binds values.
    findall(A, ( clause(kb_rules:post(Instruction, Effects), _),
                 effects_attributes(Effects, As), member(A, As) ), All),
    sort(All, Attributes).

effects_attributes([], []).
effects_attributes([E|Es], As) :-
    effect_attributes(E, A1),
    effects_attributes(Es, A2),
    append(A1, A2, As).

effect_attributes(if _ then T else E, As) :- !,
    effects_attributes(T, A1), effects_attributes(E, A2), append(A1, A2, As).
effect_attributes(if _ then T, As) :- !,
    effects_attributes(T, As).
effect_attributes(E, [A]) :-
    arg(1, E, F),
    fact_attribute(F, A).

%!  compare_models(+Run, +Expected, +Current, -Missing, -Unexpected) is det.
%
%   Missing are the sensed facts of Expected that Current lacks; Unexpected
%   the sensed facts of Current that Expected lacks (within tolerances,
%   places of Run's world).
compare_models(Run, Expected, Current, Missing, Unexpected) :-
    include(sensed_fact, Expected, E),
    include(sensed_fact, Current, C),
    with_model(Run, Current,
               ( exclude(matched_in(C), E, Missing),
                 exclude(matched_in(E), C, Unexpected) )).

%!  settle(+Run, +Expected, +Sensed, -Settled) is det.
%
%   Settled is Sensed with each fact that agrees, within tolerance, with a
%   fact of Expected replaced by that fact: where nothing went wrong,
%   CurrentModel is ExpectedModel (the paper's words), not ExpectedModel
%   plus sensor noise.
settle(Run, Expected, Sensed, Settled) :-
    with_model(Run, Sensed, maplist(settled_fact(Expected), Sensed, Settled)).

settled_fact(Expected, F, E) :-
    sensed_fact(F),
    member(E, Expected),
    same_fact(E, F), !.
settled_fact(_, F, F).

matched_in(Facts, F) :-
    member(G, Facts),
    same_fact(F, G), !.

same_fact(F, F) :- !.
same_fact(A = V1, A = V2) :-
    kb_rules:tolerance(A, Setting), !,
    kb_setting(Setting, Tol),
    (   number(V1), number(V2)
    ->  abs(V1 - V2) =< Tol
    ;   dist(V1, V2, D), D =< Tol
    ).


%!  fact_text(+Fact, -Text:string) is det.
%
%   Fact in Prolog syntax as users read it: `arm = pickup`,
%   `arm = xyz(0.5, 0.1, 0.2)`; an unbound variable prints as `_`.
fact_text(V, "_") :- var(V), !.
fact_text(X, T) :-
    compound(X), compound_name_arity(X, Op, 2),
    memberchk(Op, [=, <, >, =<, >=, =:=, =\=, +, -, *, /, is]), !,
    arg(1, X, A), arg(2, X, B),
    fact_text(A, TA), fact_text(B, TB),
    format(string(T), "~w ~w ~w", [TA, Op, TB]).
fact_text(X, T) :-
    compound(X), compound_name_arity(X, Op, 1),
    memberchk(Op, [not]), !,
    arg(1, X, A), fact_text(A, TA),
    format(string(T), "~w ~w", [Op, TA]).
fact_text(X, T) :-
    format(string(T), "~W", [X, [quoted(true), spacing(next_argument)]]).
